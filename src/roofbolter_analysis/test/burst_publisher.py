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

"""Test helper process: publish a run's topics as fast as a lockstep run would.

    python burst_publisher.py --steps N --rate R [--no-finish] [--period H] [--namespace NS]

Waits until every stream publisher is matched by a subscriber, publishes a SpeedSetpoint and
PlantStatus RUNNING, then per step k (paced at R steps/s): RotationMeasurement,
ValveCommand, PlantTruth, ControllerState and /clock, all stamped t_k = k*H (simulated
time), then PlantStatus FINISHED (unless --no-finish), waits until every reliable message is
acknowledged and prints the published counts (by full topic name) as one JSON line.  The
rig's topics are published by their relative names in the namespace NS (default
/roofbolter); /clock and /parameter_events are absolute.
"""

import argparse
import json
import sys
import time

import rclpy
from rclpy.duration import Duration

from roofbolter_analysis import topics as tp
from roofbolter_ros import qos as rosqos


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument('--steps', type=int, required=True)
    parser.add_argument('--rate', type=float, default=2000.0, help='steps per second')
    parser.add_argument('--period', type=float, default=1e-3, help='simulated step (s)')
    parser.add_argument('--no-finish', action='store_true')
    parser.add_argument('--match-timeout', type=float, default=30.0)
    parser.add_argument('--namespace', default='/roofbolter')
    options = parser.parse_args()

    from rosgraph_msgs.msg import Clock
    from roofbolter_msgs.msg import ControllerState
    from roofbolter_msgs.msg import PlantStatus
    from roofbolter_msgs.msg import PlantTruth
    from roofbolter_msgs.msg import RotationMeasurement
    from roofbolter_msgs.msg import SpeedSetpoint
    from roofbolter_msgs.msg import ValveCommand

    rclpy.init()
    node = rclpy.create_node('burst_publisher', namespace=options.namespace)
    stream = rosqos.qos_for(tp.STREAM)
    latched = rosqos.qos_for(tp.LATCHED)

    def rel(name):
        return name.split('/roofbolter/', 1)[-1]

    p_meas = node.create_publisher(RotationMeasurement, rel(tp.MEASURED_SPEED), stream)
    p_cmd = node.create_publisher(ValveCommand, rel(tp.VALVE_COMMAND), stream)
    p_truth = node.create_publisher(PlantTruth, rel(tp.PLANT_TRUTH), stream)
    p_state = node.create_publisher(ControllerState, rel(tp.CONTROLLER_STATE), stream)
    p_clock = node.create_publisher(Clock, tp.CLOCK, stream)
    p_set = node.create_publisher(SpeedSetpoint, rel(tp.ACTIVE_SETPOINT), latched)
    p_status = node.create_publisher(PlantStatus, rel(tp.PLANT_STATUS), latched)
    streams = [p_meas, p_cmd, p_truth, p_state, p_clock]
    everything = streams + [p_set, p_status]

    deadline = time.monotonic() + options.match_timeout
    while not all(p.get_subscription_count() > 0 for p in everything):
        if time.monotonic() > deadline:
            print('burst_publisher: no subscriber matched', file=sys.stderr)
            return 3
        time.sleep(0.01)

    # A parameter event stamped with this node's wall clock, amid simulated-time stamps.
    while node.count_subscribers(tp.PARAMETER_EVENTS) < 1:
        if time.monotonic() > deadline:
            print('burst_publisher: no /parameter_events subscriber', file=sys.stderr)
            return 3
        time.sleep(0.01)
    node.declare_parameter('burst_marker', 1)

    counts = {p_set.topic_name: 1, p_status.topic_name: 1}
    sp = SpeedSetpoint(speed=12.5, source='scenario')
    p_set.publish(sp)
    status = PlantStatus(state=PlantStatus.STATE_RUNNING, mode='lockstep',
                         total_steps=options.steps, period=options.period)
    p_status.publish(status)

    meas = RotationMeasurement()
    cmd = ValveCommand()
    truth = PlantTruth(stratum='coal')
    state = ControllerState(algorithm='smc_ineso')
    clock = Clock()
    start = time.monotonic()
    for k in range(options.steps):
        ns = int(round(k * options.period * 1e9))
        sec, nanosec = divmod(ns, 1_000_000_000)
        for msg in (meas, cmd, truth, state):
            msg.header.stamp.sec = sec
            msg.header.stamp.nanosec = nanosec
            msg.step = k
        clock.clock.sec = sec
        clock.clock.nanosec = nanosec
        meas.speed = 0.01 * k
        truth.time = k * options.period
        truth.speed = 0.01 * k - 0.001
        state.x_d1 = 0.01 * k
        state.u = 1.0
        cmd.current = 1.0
        p_clock.publish(clock)
        p_meas.publish(meas)
        p_state.publish(state)
        p_cmd.publish(cmd)
        p_truth.publish(truth)
        ahead = start + (k + 1) / options.rate - time.monotonic()
        if ahead > 0:
            time.sleep(ahead)
    elapsed = time.monotonic() - start
    for p in streams:
        counts[p.topic_name] = options.steps
    if not options.no_finish:
        status.state = PlantStatus.STATE_FINISHED
        status.step = max(options.steps - 1, 0)
        p_status.publish(status)
        counts[p_status.topic_name] += 1
    acked = all(p.wait_for_all_acked(Duration(seconds=30.0)) for p in everything)
    print(json.dumps({'counts': counts, 'elapsed': elapsed, 'acked': acked}), flush=True)
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
