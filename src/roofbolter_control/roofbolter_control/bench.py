"""Benchmark: microseconds per ``update`` for each controller (prints, asserts nothing).

``bench_update [--steps N] [--preset hydraulic|paper] [NAME ...]``: median and 90th
percentile of the wall time of ``Controller.update`` over N steps (default 20000) of a
closed loop on a first-order speed response (so every branch sees realistic signals), and
the same for a whole step of the node's step logic (``Stepper.measurement``: the update plus
the rules and the loss-of-control monitor, :mod:`roofbolter_control.health`).
"""

import argparse
import time
from typing import Any, List, Optional

from roofbolter_control.factory import make_controller
from roofbolter_control.registry import CONTROLLERS
from roofbolter_control.stepper import Stepper


def time_updates(name: str, steps: int = 20000, preset: str = 'hydraulic', plant: Any = None,
                 dt: float = 0.002) -> List[float]:
    """
    Time ``steps`` calls of ``update`` of controller ``name`` in a first-order loop.

    Parameters
    ----------
    name : str
        A name of :data:`roofbolter_control.registry.CONTROLLER_NAMES`.
    steps : int
        Number of ``update`` calls.
    preset : str
        'hydraulic' or 'paper' (see :func:`~roofbolter_control.factory.make_controller`).
    plant : NominalPlant, mapping, object or None
        The nominal plant of the hydraulic preset (None: the default).
    dt : float
        Sample time (s).

    Returns
    -------
    list of float
        The wall time of each call (s), sorted ascending.
    """
    c = make_controller(name, preset=preset, plant=plant)
    y = 0.0
    setpoint = c.params['setpoint_max'] * 0.8 if preset == 'hydraulic' else 5.0
    times: List[float] = []
    clock = time.perf_counter
    for k in range(steps):
        t0 = clock()
        c.update(setpoint, y, dt)
        times.append(clock() - t0)
        y += dt * 20.0 * (setpoint - y)
    times.sort()
    return times


def time_steps(name: str, steps: int = 20000, preset: str = 'hydraulic', plant: Any = None,
               dt: float = 0.002) -> List[float]:
    """
    Time ``steps`` calls of ``Stepper.measurement`` (the node's step: core + monitor).

    Parameters
    ----------
    name : str
        A controller name.
    steps : int
        Number of calls.
    preset : str
        'hydraulic' or 'paper'.
    plant : NominalPlant or None
        The design plant (None: the default).
    dt : float
        Control period (s).

    Returns
    -------
    list of float
        The wall time of each call (s), sorted ascending.
    """
    c = make_controller(name, preset=preset, plant=plant)
    setpoint = c.params['setpoint_max'] * 0.8 if preset == 'hydraulic' else 5.0
    st = Stepper(c, c.params['setpoint_max'])
    st.setpoint(0, setpoint)
    h_ns = int(round(dt * 1e9))
    y = 0.0
    times: List[float] = []
    clock = time.perf_counter
    for k in range(steps):
        t0 = clock()
        st.measurement(1, k, k * h_ns, y)
        times.append(clock() - t0)
        y += dt * 20.0 * (setpoint - y)
    times.sort()
    return times


def main(argv: Optional[List[str]] = None) -> int:
    """
    Print the median and 90th percentile of ``update`` and of a Stepper step per controller.

    Parameters
    ----------
    argv : list of str or None
        Command-line arguments (None: ``sys.argv[1:]``).

    Returns
    -------
    int
        0.

    Raises
    ------
    SystemExit
        Status 2 with an ``error:`` line for ``--steps`` < 1 or an unknown controller.
    """
    parser = argparse.ArgumentParser(prog='bench_update', description=__doc__.splitlines()[0])
    parser.add_argument('names', nargs='*', default=list(CONTROLLERS))
    parser.add_argument('--steps', type=int, default=20000)
    parser.add_argument('--preset', default='hydraulic', choices=('hydraulic', 'paper'))
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error('--steps: must be >= 1, got %d' % args.steps)
    unknown = [n for n in args.names if n not in CONTROLLERS]
    if unknown:
        parser.error('unknown controller(s) %s; valid: %s'
                     % (', '.join(unknown), ', '.join(CONTROLLERS)))
    print('%-16s %10s %10s %14s %10s   (%d steps, preset %s)'
          % ('controller', 'median us', 'p90 us', 'step median us', 'step p90', args.steps,
             args.preset))
    for name in args.names:
        t = time_updates(name, args.steps, args.preset)
        s = time_steps(name, args.steps, args.preset)
        print('%-16s %10.2f %10.2f %14.2f %10.2f' % (
            name, 1e6 * t[len(t) // 2], 1e6 * t[int(0.9 * len(t))], 1e6 * s[len(s) // 2],
            1e6 * s[int(0.9 * len(s))]))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
