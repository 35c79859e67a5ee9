"""A fresh process that does what ``ros2 topic pub --once`` / ``ros2 topic echo`` do (Jazzy).

    python ros2cli_like.py pub-once TOPIC SPEED SOURCE [--wait N] [--keep-alive S]
    python ros2cli_like.py echo TOPIC COUNT [--timeout S]

Modelled on ros2cli's jazzy branch, ``ros2topic/verb/pub.py`` and ``echo.py``: a new node
(a new participant) with rclpy's default event handlers (they print the incompatible-QoS
warnings ros2cli prints); ``pub-once``: QoS profile 'default' (reliable, volatile,
keep_last 10), wait polling every 0.1 s until ``N`` (default 1) subscriptions matched, publish
one SpeedSetpoint, sleep ``--keep-alive`` 0.1 s, exit 0. ``echo``: QoS 'sensor_data' adapted
to the publishers in the graph (all reliable: reliable; all transient_local: transient_local),
print each message's speed, step and source on one line, exit 0 after COUNT messages, 1 on
time out. Only for the tests: the tests must not depend on ros2cli being installed.
"""

import argparse
import sys
import time

import rclpy
from rclpy.qos import QoSDurabilityPolicy
from rclpy.qos import QoSPresetProfiles
from rclpy.qos import QoSReliabilityPolicy
from roofbolter_msgs.msg import SpeedSetpoint

DEFAULT_WAIT_TIME = 0.1     # ros2cli pub.py: poll period of the wait for subscriptions (s)
KEEP_ALIVE = 0.1            # ros2cli pub.py --keep-alive default (s)


def pub_once(node, topic, speed, source, wait, keep_alive=KEEP_ALIVE):
    pub = node.create_publisher(SpeedSetpoint, topic,
                                QoSPresetProfiles.get_from_short_key('default'))
    while pub.get_subscription_count() < wait:
        time.sleep(DEFAULT_WAIT_TIME)
    pub.publish(SpeedSetpoint(speed=speed, source=source))
    print('publisher: published %r' % speed, flush=True)
    time.sleep(keep_alive)
    return 0


def echo_qos(node, topic):
    qos = QoSPresetProfiles.get_from_short_key('sensor_data')
    infos = node.get_publishers_info_by_topic(topic)
    if not infos:
        return qos
    if all(i.qos_profile.reliability == QoSReliabilityPolicy.RELIABLE for i in infos):
        qos.reliability = QoSReliabilityPolicy.RELIABLE
    else:
        qos.reliability = QoSReliabilityPolicy.BEST_EFFORT
    if all(i.qos_profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL for i in infos):
        qos.durability = QoSDurabilityPolicy.TRANSIENT_LOCAL
    else:
        qos.durability = QoSDurabilityPolicy.VOLATILE
    return qos


def echo(node, topic, count, timeout):
    # ros2cli waits for the topic's type in the graph first: wait for a publisher likewise
    deadline = time.monotonic() + timeout
    while not node.get_publishers_info_by_topic(topic) and time.monotonic() < deadline:
        time.sleep(0.1)
    got = []

    def on_message(msg):
        got.append(msg)
        print('speed: %r step: %d source: %s' % (msg.speed, msg.step, msg.source), flush=True)

    node.create_subscription(SpeedSetpoint, topic, on_message, echo_qos(node, topic))
    while len(got) < count and time.monotonic() < deadline:
        rclpy.spin_once(node, timeout_sec=0.05)
    return 0 if len(got) >= count else 1


def main():
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers(dest='verb', required=True)
    p = sub.add_parser('pub-once')
    p.add_argument('topic')
    p.add_argument('speed', type=float)
    p.add_argument('source')
    p.add_argument('--wait', type=int, default=1)
    p.add_argument('--keep-alive', type=float, default=KEEP_ALIVE)
    e = sub.add_parser('echo')
    e.add_argument('topic')
    e.add_argument('count', type=int)
    e.add_argument('--timeout', type=float, default=60.0)
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node('_ros2cli_%d' % __import__('os').getpid())
    try:
        if args.verb == 'pub-once':
            return pub_once(node, args.topic, args.speed, args.source, args.wait,
                            args.keep_alive)
        return echo(node, args.topic, args.count, args.timeout)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    sys.exit(main())
