"""The run-time half of the contract: stop flag, stamps, message classes, QoS, once-filter."""

import signal

from builtin_interfaces.msg import Time
import pytest
from rclpy.qos import DurabilityPolicy
from rclpy.qos import ReliabilityPolicy
from roofbolter_ros import names
from roofbolter_ros import node
from roofbolter_ros import qos


def test_the_stop_flag_is_set_by_sigterm_and_names_it():
    flag = node.StopFlag()
    old = flag.install()
    try:
        assert not flag and flag.name is None
        signal.raise_signal(signal.SIGTERM)
        assert flag and flag.signal == signal.SIGTERM and flag.name == 'SIGTERM'
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


def test_stamps_round_to_the_nanosecond_both_ways():
    stamp = node.stamp_from_seconds(Time(), 12.3456789014)
    assert (stamp.sec, stamp.nanosec) == (12, 345678901)
    assert node.stamp_ns(stamp) == 12_345_678_901
    assert node.seconds_from_stamp(stamp) == 12 + 345678901e-9


def test_message_class_imports_a_type_or_says_why_not():
    assert node.message_class('builtin_interfaces/msg/Time') is Time
    assert node.message_class('builtin_interfaces/Time') is Time
    with pytest.raises(LookupError, match='not a type name'):
        node.message_class('Time')
    with pytest.raises(LookupError, match='not installed'):
        node.message_class('no_such_pkg/msg/X')


def test_one_definition_of_each_profile():
    stream, latched, command = qos.qos_for(names.STREAM), qos.latched_qos(), qos.command_qos()
    assert stream == qos.data_qos() and stream.depth == 1000
    assert stream.durability == DurabilityPolicy.VOLATILE
    assert latched.depth == 1 and latched.durability == DurabilityPolicy.TRANSIENT_LOCAL
    assert command.depth == 10 and command.durability == DurabilityPolicy.VOLATILE
    assert {p.reliability for p in (stream, latched, command)} == {ReliabilityPolicy.RELIABLE}
    assert qos.qos_for(names.LATCHED, 1000).depth == 1000
    assert qos.qos_for(names.REQUEST) == command == qos.request_qos()
    with pytest.raises(ValueError, match='unknown QoS class'):
        qos.qos_for('bursty')


def test_replay_offers_what_was_recorded():
    got = qos.qos_from_recorded([{'reliability': 'best_effort', 'durability': 'volatile',
                                  'history': 'keep_last', 'depth': 5}])
    assert got.reliability == ReliabilityPolicy.BEST_EFFORT and got.depth == 5
    got = qos.qos_from_recorded([{'reliability': 'reliable', 'durability': 'transient_local',
                                  'history': 'keep_all', 'depth': 0}], names.LATCHED)
    assert got.durability == DurabilityPolicy.TRANSIENT_LOCAL and got.depth == 1
    assert qos.qos_from_recorded([]) == qos.data_qos()


def test_policy_names_are_the_short_ones():
    from rclpy.qos import QoSPolicyKind
    assert qos.policy_name(QoSPolicyKind.RELIABILITY) == 'RELIABILITY'
    assert qos.policy_name(QoSPolicyKind.DURABILITY) == 'DURABILITY'
