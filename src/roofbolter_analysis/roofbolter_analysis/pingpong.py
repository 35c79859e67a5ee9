"""Bare rclpy ping-pong between two processes: the transport floor of the lockstep loop.

    python -m roofbolter_analysis.pingpong [--count N]

One process publishes ``std_msgs/UInt64`` on ``/pingpong/ping`` and waits for the echo on
``/pingpong/pong`` before sending the next; the other echoes. Both use the same executor and
QoS as our nodes (``roofbolter_ros.node.make_executor``, spun with ``spin_once``;
reliable keep-last 1000). Prints the round trips per
second (median of the whole run) and returns them from :func:`measure`.
"""

import argparse
import os
import subprocess
import sys
import time
from typing import Any, Dict, Mapping, Optional, Sequence


def _qos():
    from roofbolter_ros import qos
    return qos.data_qos()


def _echo_node(stop):
    from rclpy.node import Node
    from std_msgs.msg import UInt64
    node = Node('pingpong_echo')
    pub = node.create_publisher(UInt64, '/pingpong/pong', _qos())
    node.create_subscription(UInt64, '/pingpong/ping', pub.publish, _qos())
    return node


def _echo():
    from roofbolter_ros.node import run_node
    return run_node(_echo_node, 'pingpong')


def measure(count: int = 5000, env: Optional[Mapping[str, str]] = None,
            timeout: float = 120.0) -> float:
    """
    Run ``count`` round trips against an echo process; return round trips per second.

    Parameters
    ----------
    count : int, optional
        Round trips (count).
    env : mapping of str to str, optional
        The echo process's environment (default ``os.environ``; ``ROS_DOMAIN_ID`` is used).
    timeout : float, optional
        Longest wait for the echo process and the round trips (s).

    Returns
    -------
    float
        Round trips per second (1/s).
    """
    import rclpy
    from rclpy.node import Node
    from roofbolter_ros.node import make_executor
    from std_msgs.msg import UInt64

    env = dict(os.environ if env is None else env)
    echo = subprocess.Popen([sys.executable, '-m', 'roofbolter_analysis.pingpong', '--echo'],
                            env=env, stdin=subprocess.DEVNULL, start_new_session=True)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(env.get('ROS_DOMAIN_ID', '0')))
    node = Node('pingpong', context=ctx)
    executor = make_executor(context=ctx)
    executor.add_node(node)
    pub = node.create_publisher(UInt64, '/pingpong/ping', _qos())
    state: Dict[str, Any] = {'n': 0, 't0': None, 't1': None}

    def on_pong(msg):
        state['n'] += 1
        if state['n'] == 1:
            state['t0'] = time.perf_counter()
        if state['n'] <= count:
            pub.publish(UInt64(data=state['n']))
        else:
            state['t1'] = time.perf_counter()

    node.create_subscription(UInt64, '/pingpong/pong', on_pong, _qos())
    deadline = time.monotonic() + timeout
    try:
        while pub.get_subscription_count() < 1 or node.count_publishers('/pingpong/pong') < 1:
            executor.spin_once(timeout_sec=0.05)
            if time.monotonic() > deadline:
                raise RuntimeError('pingpong: the echo process did not appear')
        executor.spin_once(timeout_sec=0.3)
        pub.publish(UInt64(data=0))
        while state['t1'] is None:
            executor.spin_once(timeout_sec=1.0)
            if time.monotonic() > deadline:
                raise RuntimeError('pingpong: time out after %d round trips' % state['n'])
    finally:
        echo.send_signal(2)
        try:
            echo.wait(10)
        except subprocess.TimeoutExpired:
            echo.kill()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    return count / (state['t1'] - state['t0'])


def main(argv: Optional[Sequence[str]] = None) -> int:
    """
    Run ``pingpong [--count N]``: print the bare rclpy round trips per second.

    Parameters
    ----------
    argv : sequence of str, optional
        The command line after the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0.
    """
    ap = argparse.ArgumentParser(prog='pingpong', description=__doc__.splitlines()[0])
    ap.add_argument('--count', type=int, default=5000, help='round trips (default 5000)')
    ap.add_argument('--echo', action='store_true', help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.echo:
        _echo()
        return 0
    print('bare rclpy ping-pong: %.0f round trips/s' % measure(args.count))
    return 0


if __name__ == '__main__':
    sys.exit(main())
