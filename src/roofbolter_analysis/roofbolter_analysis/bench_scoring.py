# Copyright 2025 Roofbolter control maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""`bench_scoring`: scoring throughput in messages per second (prints, asserts nothing).

    bench_scoring [--steps N] [--repeat R] [--keep DIR]

Writes a synthetic bag of N steps (ControllerState + PlantTruth + RotationMeasurement +
ValveCommand + /clock per step, serialized with rosbags from the installed definitions),
then times the raw scan of the bag module (`read_raw`: mcap's SeekingReader with the bag's
checks) against the same scan with rosbags (`rosbags.rosbag2.Reader.messages`) and with
mcap alone (`make_reader(...).iter_messages`), read_bag decoding of the two scored topics,
and score_bag.
"""

import argparse
import math
from pathlib import Path
import tempfile
import time
from typing import Any, Iterable, List, Optional, Union

from . import bag as bagmod

from . import msgdefs
from . import scoring
from . import topics as topics_mod
from . import writer as writermod


def _store(types: Iterable[str]) -> Any:
    decoder = bagmod.Decoder()
    for typ in types:
        decoder.add(typ, 'ros2msg', msgdefs.message_definition(typ))
    return decoder._store


def write_synthetic_bag(path: Union[str, Path], steps: int, period: float = 1e-3) -> int:
    """
    Write a bag of `steps` lockstep steps with period `period` (s); return message count.

    Parameters
    ----------
    path : str or pathlib.Path
        The bag directory to create (it must not exist).
    steps : int
        Number of steps; each writes the five topics once.
    period : float
        Time between steps (s).

    Returns
    -------
    int
        The number of messages written (5 per step).
    """
    types = [topics_mod.CONTROLLER_STATE_TYPE, topics_mod.PLANT_TRUTH_TYPE,
             topics_mod.ROTATION_MEASUREMENT_TYPE, topics_mod.VALVE_COMMAND_TYPE,
             topics_mod.CLOCK_TYPE]
    store = _store(types)
    t = store.types
    time_cls = t['builtin_interfaces/msg/Time']
    header_cls = t['std_msgs/msg/Header']
    writer = writermod.BagWriter(path)
    h_cs = writer.add_topic(topics_mod.CONTROLLER_STATE, types[0])
    h_pt = writer.add_topic(topics_mod.PLANT_TRUTH, types[1])
    h_ms = writer.add_topic(topics_mod.MEASURED_SPEED, types[2])
    h_vc = writer.add_topic(topics_mod.VALVE_COMMAND, types[3])
    h_ck = writer.add_topic(topics_mod.CLOCK, types[4])
    for k in range(steps):
        ns = int(round(k * period * 1e9))
        stamp = time_cls(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)
        header = header_cls(stamp=stamp, frame_id='')
        x_d1 = 20.0 * (1.0 - math.exp(-k * period))
        x2 = x_d1 - 0.1 * math.sin(k * period * 3.0)
        u = 1.0 + 0.5 * math.cos(k * period * 2.0)
        cs = t[types[0]](header=header, step=k, algorithm='smc_ineso', x_d=20.0, x_d1=x_d1,
                         x_d2=0.0, x_d1_ddot=0.0, y=x2, e=x_d1 - x2, e_dot=0.0, e_int=0.0,
                         s=0.0, x2_hat=x2, x3_hat=0.0, x4_hat=1.0, observer_input=2.0,
                         observer_gain=1.0, e4_hat=0.0, f_hat=1.0, u0=0.0, u=u, current=u + 0.1,
                         saturated=False, compute_time=1e-5, health=0, diverged=0,
                         lost_control=0)
        pt = t[types[1]](header=header, step=k, time=k * period, angle=0.0, speed=x2,
                         acceleration=0.0, jerk=0.0, load_pressure=1e6, spool_position=0.0,
                         current=u, load_torque=10.0, gain_f=1.0, total_disturbance=1.0,
                         setpoint=20.0, stratum_index=0, stratum='coal', depth=0.0,
                         event='' if k % 1000 else 'jam')
        ms = t[types[2]](header=header, epoch=1, step=k, speed=x2)
        vc = t[types[3]](header=header, epoch=1, step=k, current=u + 0.1)
        ck = t[types[4]](clock=stamp)
        for handle, msg, typ in ((h_ms, ms, types[2]), (h_cs, cs, types[0]),
                                 (h_vc, vc, types[3]), (h_pt, pt, types[1]),
                                 (h_ck, ck, types[4])):
            writer.write(handle, ns, bytes(store.serialize_cdr(msg, typ)))
    writer.close()
    return sum(writer.message_counts.values())


def _rosbags_scan(path: Path) -> int:
    from rosbags.rosbag2 import Reader
    with Reader(path) as reader:
        return sum(1 for _ in reader.messages())


def _mcap_scan(path: Path) -> int:
    from mcap.reader import make_reader
    with open(path / f'{path.name}_0.mcap', 'rb') as f:
        return sum(1 for _ in make_reader(f).iter_messages(log_time_order=False))


def main(args: Optional[List[str]] = None) -> int:
    """
    Write the synthetic bag and print the throughput of each way of reading it.

    Parameters
    ----------
    args : list of str or None
        Command-line arguments (None: ``sys.argv[1:]``).

    Returns
    -------
    int
        0.

    Raises
    ------
    SystemExit
        Status 2 with an ``error:`` line for ``--steps`` or ``--repeat`` < 1.
    """
    parser = argparse.ArgumentParser(prog='bench_scoring', description=__doc__.split('\n')[0])
    parser.add_argument('--steps', type=int, default=20000)
    parser.add_argument('--repeat', type=int, default=3)
    parser.add_argument('--keep', metavar='DIR', help='write the bag here and keep it')
    options = parser.parse_args(args)
    for name in ('steps', 'repeat'):
        if getattr(options, name) < 1:
            parser.error('--%s: must be >= 1, got %d' % (name, getattr(options, name)))
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(options.keep) if options.keep else Path(tmp, 'bench_bag')
        t0 = time.perf_counter()
        total = write_synthetic_bag(path, options.steps)
        t_write = time.perf_counter() - t0
        scored = 2 * options.steps
        print(f'bag: {path} ({total} messages, {options.steps} steps), written in '
              f'{t_write:.3f} s ({total / t_write:,.0f} msg/s through BagWriter incl. '
              'rosbags serialisation)')
        for label, func, count in (
                ('raw scan (read_raw, all topics)',
                 lambda: sum(1 for _ in bagmod.read_raw(path)), total),
                ('raw scan (rosbags Reader.messages, all topics)',
                 lambda: _rosbags_scan(path), total),
                ('raw scan (mcap iter_messages, all topics)', lambda: _mcap_scan(path), total),
                ('decode (read_bag, 2 scored topics)',
                 lambda: sum(1 for _ in bagmod.read_bag(
                     path, topics=[topics_mod.CONTROLLER_STATE, topics_mod.PLANT_TRUTH])),
                 scored),
                ('score_bag (decode + join + 8 indices)', lambda: scoring.score_bag(path),
                 scored)):
            best = math.inf
            for _ in range(options.repeat):
                t0 = time.perf_counter()
                func()
                best = min(best, time.perf_counter() - t0)
            print(f'{label}: {best:.3f} s, {count / best:,.0f} messages/s')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
