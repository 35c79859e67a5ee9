"""The pure ROS contract: relative names, namespaces, topic specs (roofbolter_ros.names)."""

import pytest
from roofbolter_ros import names
from roofbolter_ros import yamlio


def test_the_rig_topics_are_relative_and_clock_and_events_absolute():
    rig = [t for t, _, _ in names.RUN_TOPICS if not t.startswith('/')]
    assert rig == ['measured_speed', 'valve_command', 'active_setpoint', 'plant_truth',
                   'controller_state', 'plant_status']
    absolute = [t for t, _, _ in names.RUN_TOPICS if t.startswith('/')]
    assert absolute == ['/clock', '/parameter_events']
    assert names.KNOWN_CLASSES['active_setpoint'] == names.LATCHED
    # the setpoint requests: known, volatile (ros2 topic pub's default), not recorded
    assert names.KNOWN_CLASSES['setpoint'] == names.REQUEST
    assert 'setpoint' not in [t for t, _, _ in names.RUN_TOPICS]
    assert names.KNOWN_CLASSES['plant_status'] == names.LATCHED
    assert names.KNOWN_CLASSES['measured_speed'] == names.STREAM
    assert names.PER_STEP_TYPES == {names.ROTATION_MEASUREMENT_TYPE, names.VALVE_COMMAND_TYPE,
                                    names.PLANT_TRUTH_TYPE, names.CONTROLLER_STATE_TYPE}


def test_qualify_resolves_in_the_default_or_a_given_namespace():
    assert names.NAMESPACE == '/roofbolter'
    assert names.qualify('measured_speed') == '/roofbolter/measured_speed'
    assert names.qualify('setpoint', '/rig2') == '/rig2/setpoint'
    assert names.qualify('setpoint', 'rig2/') == '/rig2/setpoint'
    assert names.qualify('setpoint', '/') == '/setpoint'
    assert names.qualify('/clock', '/rig2') == '/clock'
    assert names.relative('/rig2/setpoint', '/rig2') == 'setpoint'
    assert names.relative('/rig3/setpoint', '/rig2') == '/rig3/setpoint'


@pytest.mark.parametrize('bad', ['/2rig', '/rig-2', '/a//b', '/rig 2', '/r\u00e9'])
def test_invalid_namespaces_are_refused_with_a_reason(bad):
    with pytest.raises(ValueError, match='not a valid ROS namespace'):
        names.check_namespace(bad)


def test_a_topic_spec_gets_its_known_type_by_its_relative_name():
    assert names.parse_topic_spec('plant_truth') == ('/roofbolter/plant_truth',
                                                     names.PLANT_TRUTH_TYPE)
    assert names.parse_topic_spec('/rig1/plant_truth', '/rig1') == ('/rig1/plant_truth',
                                                                    names.PLANT_TRUTH_TYPE)
    assert names.parse_topic_spec('/clock') == ('/clock', names.CLOCK_TYPE)
    assert names.parse_topic_spec('/x:std_msgs/msg/Float64') == ('/x', 'std_msgs/msg/Float64')
    assert names.parse_topic_spec('/x') == ('/x', None)


def test_the_step_topics_are_the_per_step_ones_and_the_clock():
    assert names.STEP_TOPICS == ('measured_speed', 'valve_command', 'plant_truth',
                                 'controller_state', '/clock')
    assert (names.STATE_WAITING, names.STATE_RUNNING, names.STATE_FINISHED) == (0, 1, 2)


def test_package_path_finds_the_named_packages_files():
    path = yamlio.package_path('config', 'hydraulics.yaml', package='roofbolter_plant')
    assert path.endswith('roofbolter_plant/config/hydraulics.yaml')
    with open(path, encoding='utf-8') as f:
        assert f.read(1)
    assert yamlio.package_path('scenarios', package='roofbolter_plant').endswith(
        'roofbolter_plant/scenarios')


def test_package_path_names_no_package_by_itself():
    with pytest.raises(TypeError):
        yamlio.package_path('config', 'hydraulics.yaml')
