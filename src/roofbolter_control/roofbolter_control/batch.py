"""Batch runs without ROS: a controller against the plant session, as the node graph runs it.

    python -m roofbolter_control.batch [--scenario default] [--controllers a,b] [--preset P]

:func:`run_in_process` is the lockstep loop of the node graph in a plain loop: the same
:class:`roofbolter_plant.session.PlantSession` (seeded noise, step-indexed setpoints, command
validation), the same step logic (:class:`roofbolter_control.stepper.Stepper`, dt from the
stamps k h) and the same controller core designed for the scenario's period, so its currents
equal the ones a lockstep run records, bit for bit (``test/test_launcher.py`` checks it).
The command prints, per controller, MAAE and MEAE of e = x_d1 - x2 (x2 the true speed,
rad/s), the largest |e| in the last second and the share of steps with u clipped.
"""

import argparse
import sys

import numpy as np


def run_in_process(name, scenario, preset='hydraulic', params=None):
    """
    Run controller ``name`` on ``scenario`` (a Scenario); return a dict of numpy arrays.

    The controller is designed for the scenario's period (``h`` = ``scenario.period``; an
    ``h`` in ``params`` that differs raises ValueError, as the node refuses such a plant). Each
    step goes through :class:`roofbolter_control.stepper.Stepper` with the integer-ns stamps
    ``k h`` of a lockstep plant, as the node runs it.

    Keys: ``t`` (s), ``current`` (A, commanded), ``e`` (x_d1 - true speed, rad/s),
    ``saturated`` (bool), all per step k = 0 .. total_steps - 1 (e at t_k, before step k is
    integrated), and ``final_speed`` (rad/s, after the last step).
    """
    from roofbolter_control.controllers import make_controller
    from roofbolter_control.stepper import Stepper
    from roofbolter_plant.session import PlantSession

    session = PlantSession(scenario)
    h = scenario.period
    ctrl = make_controller(name, params=dict(params or {}, h=(params or {}).get('h', h)),
                           preset=preset, plant=scenario.params)
    stepper = Stepper(ctrl, scenario.params.speed_max)
    stepper.plant_status(0, h)
    if stepper.refusing:
        raise ValueError('controller h = %r s differs from the scenario period %r s'
                         % (stepper.h, h))
    for step, speed in session.setpoint_changes():
        stepper.setpoint(step, float(speed), 'scenario')
    n = scenario.total_steps
    out = {'t': np.arange(n) * h, 'current': np.zeros(n), 'e': np.zeros(n),
           'saturated': np.zeros(n, dtype=bool)}
    for k in range(n):
        stamp = int(round(k * h * 1e9))        # ns, as ros_common.stamp_from_seconds
        current = stepper.measurement(0, k, stamp, session.measured).current
        comps = ctrl.components
        out['current'][k] = current
        out['e'][k] = comps['x_d1'] - session.plant.speed
        out['saturated'][k] = comps['saturated']
        session.apply(current)
    out['final_speed'] = session.plant.speed
    out['counters'] = dict(stepper.counters)
    return out


def main(argv=None):
    from roofbolter_control.controllers import CONTROLLERS
    from roofbolter_plant.scenario import Scenario

    ap = argparse.ArgumentParser(prog='batch', description=__doc__.splitlines()[0])
    ap.add_argument('--scenario', default='default')
    ap.add_argument('--controllers', default=','.join(CONTROLLERS))
    ap.add_argument('--preset', default='hydraulic', choices=('hydraulic', 'paper'))
    args = ap.parse_args(argv)
    scenario = Scenario.load(args.scenario)
    print('| controller | MAAE (rad/s) | MEAE (rad/s) | max abs(e) last 1 s | u clipped |')
    print('| --- | ---: | ---: | ---: | ---: |')
    last = int(round(1.0 / scenario.period))
    for name in args.controllers.split(','):
        r = run_in_process(name.strip(), scenario, args.preset)
        e = np.abs(r['e'])
        print('| %s | %.3f | %.3f | %.3f | %.1f %% |'
              % (name, e.max(), e.mean(), e[-last:].max(), 100 * r['saturated'].mean()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
