"""Plant and controller as managed nodes, driven over their standard lifecycle services."""

import signal

from graph import output
from graph import start_node
from graph import stop
from graph import wait_for_text
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState
from lifecycle_msgs.srv import GetState
from roofbolter_control.factory import make_controller
from roofbolter_msgs.msg import ControllerState
from roofbolter_msgs.msg import PlantStatus
from roofbolter_msgs.msg import RotationMeasurement
from roofbolter_msgs.msg import SpeedSetpoint
from roofbolter_msgs.msg import ValveCommand
from roofbolter_plant.hydraulics import load_params
from roofbolter_ros import node as rosnode
from roofbolter_ros import qos

PLANT = 'roofbolter_plant.plant_node'
CONTROLLER = 'roofbolter_control.controller_node'
H = 0.002


GOALS = {'configure': 'inactive', 'activate': 'active', 'deactivate': 'inactive',
         'cleanup': 'unconfigured', 'shutdown': 'finalized'}


def _call(probe, srv_type, name, request, tries=6):
    """Call a service; None if no answer came (a response can be lost while matching)."""
    client = probe.create_client(srv_type, name)
    assert client.wait_for_service(timeout_sec=90.0), name   # a loaded machine starts slowly
    for _ in range(tries):
        future = client.call_async(request)
        if probe.spin_until(future.done, timeout=5.0):
            return future.result()
        client.remove_pending_request(future)
        if srv_type is ChangeState:
            return None                 # served or not: the caller asks get_state
    raise AssertionError('no answer from %s' % name)


def _state(probe, node):
    return _call(probe, GetState, node + '/get_state', GetState.Request()).current_state.label


def _change(probe, node, label, proc=None):
    request = ChangeState.Request(transition=Transition(label=label))
    for _ in range(6):
        response = _call(probe, ChangeState, node + '/change_state', request)
        if response is not None:
            return response.success
        if label == 'shutdown' and proc is not None:
            # finalized, the process ends and its services with it: an answer still on its
            # way is lost (beside two busy loops), so the exit is the answer
            return proc.wait(30) == 0
        before = _state(probe, node)
        if before == GOALS[label]:
            return True                 # served; only the answer was lost
    raise AssertionError('no answer from %s/change_state' % node)


def test_the_plant_goes_through_the_standard_states_on_request(probe):
    proc = start_node(PLANT, '-p', 'scenario:=step', '-p', 'autostart:=false')
    try:
        node = '/roofbolter/plant'
        assert _state(probe, node) == 'unconfigured'
        assert not _change(probe, node, 'activate')        # not from unconfigured
        assert _change(probe, node, 'configure')
        assert wait_for_text(proc, 'plant ready'), output(proc)
        assert _state(probe, node) == 'inactive'
        assert _change(probe, node, 'activate') and _state(probe, node) == 'active'
        assert _change(probe, node, 'deactivate') and _state(probe, node) == 'inactive'
        assert _change(probe, node, 'cleanup') and _state(probe, node) == 'unconfigured'
        assert _change(probe, node, 'shutdown', proc)
        assert proc.wait(30) == 0             # finalized: the process ends by itself
    finally:
        stop(proc)
    assert 'Traceback' not in output(proc)


def test_configure_with_a_bad_parameter_fails_and_the_node_stays_unconfigured(probe):
    proc = start_node(PLANT, '-p', 'mode:=sideways', '-p', 'autostart:=false')
    try:
        node = '/roofbolter/plant'
        assert _state(probe, node) == 'unconfigured'
        assert not _change(probe, node, 'configure')
        assert _state(probe, node) == 'unconfigured'
        assert wait_for_text(proc, "configure failed: mode: must be one of ('lockstep', "
                                   "'realtime'), got 'sideways'"), output(proc)
        assert proc.poll() is None            # still there, to be configured again
    finally:
        assert stop(proc) == 0
    # with autostart (the default) the same start is one line and exit 2
    proc = start_node(PLANT, '-p', 'mode:=sideways')
    assert proc.wait(30) == 2
    lines = [ln for ln in output(proc).splitlines() if ln.startswith('plant_node: error:')]
    assert lines == ["plant_node: error: mode: must be one of ('lockstep', 'realtime'), "
                     "got 'sideways'"], output(proc)


def test_a_controller_start_value_against_a_rule_of_the_core_fails_configure_until_mended(
        probe):
    # the core is built once, in on_configure: h0 <= h passes both declared ranges, breaks
    # Eq. 13's rule, so configure fails and the node stays unconfigured, to be mended
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    start = ('-p', 'algorithm:=smc_ineso', '-p', 'h0:=0.0005', '-p', 'h:=0.001')
    proc = start_node(CONTROLLER, *start, '-p', 'autostart:=false')
    node = '/roofbolter/controller'
    try:
        assert _state(probe, node) == 'unconfigured'
        assert not _change(probe, node, 'configure')
        assert _state(probe, node) == 'unconfigured'
        assert wait_for_text(proc, 'configure failed: h0 must be > h (Eq. 13), got h0 = '
                                   '0.0005, h = 0.001'), output(proc)
        req = SetParameters.Request(parameters=[Parameter('h0', value=0.002)
                                                .to_parameter_msg()])
        assert _call(probe, SetParameters, node + '/set_parameters', req).results[0].successful
        assert _change(probe, node, 'configure') and _state(probe, node) == 'inactive'
    finally:
        assert stop(proc, signal.SIGINT) == 0
    # with autostart (the default) the same start is one line and exit 2
    proc = start_node(CONTROLLER, *start)
    assert proc.wait(30) == 2
    lines = [ln for ln in output(proc).splitlines() if 'error' in ln.lower()]
    assert lines == ['controller_node: error: h0 must be > h (Eq. 13), got h0 = 0.0005, '
                     'h = 0.001'], output(proc)


class _Fake:
    """The plant's side of the controller: measurements, a latched setpoint, the answers."""

    def __init__(self, probe):
        self.probe = probe
        data = qos.data_qos()
        self.cmds = probe.collect(ValveCommand, '/roofbolter/valve_command', data)
        self.states = probe.collect(ControllerState, '/roofbolter/controller_state', data)
        self.pub = probe.create_publisher(RotationMeasurement, '/roofbolter/measured_speed',
                                          data)
        self.sp = probe.create_publisher(SpeedSetpoint, '/roofbolter/active_setpoint',
                                         qos.latched_qos())
        self.status = probe.create_publisher(PlantStatus, '/roofbolter/plant_status',
                                             qos.latched_qos())

    def measure(self, step, speed):
        msg = RotationMeasurement(step=step, speed=speed, epoch=7)
        rosnode.stamp_from_seconds(msg.header.stamp, step * H)
        self.pub.publish(msg)

    def answer(self, step):
        assert self.probe.spin_until(lambda: any(c.step == step for c in self.cmds)), step
        return [c for c in self.cmds if c.step == step][-1].current


def test_deactivate_sends_a_safe_command_and_a_reconfigure_resets_the_observers(probe):
    proc = start_node(CONTROLLER, '-p', 'algorithm:=smc_ineso')
    node = '/roofbolter/controller'
    try:
        fake = _Fake(probe)
        assert wait_for_text(proc, 'ready'), output(proc)
        assert _state(probe, node) == 'active'            # autostart
        assert probe.spin_until(lambda: fake.pub.get_subscription_count() >= 1
                                and fake.sp.get_subscription_count() >= 1)
        fake.sp.publish(SpeedSetpoint(step=0, speed=40.0, source='test'))
        assert wait_for_text(proc, 'x_d = 40.000 rad/s'), output(proc)
        ref = make_controller('smc_ineso', plant=load_params(None))
        speeds = [0.0, 2.0, 5.0, 9.0]
        for k, y in enumerate(speeds):
            fake.measure(k, y)
            assert fake.answer(k) == ref.update(40.0, y, H)
        assert fake.answer(3) != 0.0
        # deactivate: one command with the safe current for the last measurement
        n = len(fake.cmds)
        assert _change(probe, node, 'deactivate') and _state(probe, node) == 'inactive'
        assert probe.spin_until(lambda: len(fake.cmds) > n)
        safe = fake.cmds[-1]
        assert (safe.epoch, safe.step, safe.current) == (7, 3, 0.0)
        # inactive: measurements are not answered
        fake.measure(4, 9.5)
        assert not probe.spin_until(lambda: any(c.step == 4 for c in fake.cmds), timeout=1.0)
        # cleanup, configure, activate: a fresh core (observers and integrators reset)
        assert _change(probe, node, 'cleanup') and _state(probe, node) == 'unconfigured'
        assert _change(probe, node, 'configure') and _change(probe, node, 'activate')
        fresh = make_controller('smc_ineso', plant=load_params(None))
        fake.measure(5, 9.5)
        first = fake.answer(5)
        assert first == fresh.update(40.0, 9.5, H)            # the setpoint stays in force
        assert first != ref.update(40.0, 9.5, H)              # not the continued core
        # deactivate + activate alone resets too
        assert _change(probe, node, 'deactivate') and _change(probe, node, 'activate')
        fresh = make_controller('smc_ineso', plant=load_params(None))
        fake.measure(6, 9.7)
        assert fake.answer(6) == fresh.update(40.0, 9.7, H)
    finally:
        assert stop(proc, signal.SIGINT) == 0
    assert 'Traceback' not in output(proc)


def test_run_time_parameter_validation_works_in_every_state(probe):
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    proc = start_node(CONTROLLER, '-p', 'algorithm:=smc_ineso', '-p', 'autostart:=false')
    node = '/roofbolter/controller'

    def set_k4(value):
        req = SetParameters.Request(parameters=[Parameter('k4', value=value)
                                                .to_parameter_msg()])
        return _call(probe, SetParameters, node + '/set_parameters', req).results[0]
    try:
        assert _state(probe, node) == 'unconfigured'
        bad = set_k4(1.0)
        assert not bad.successful and bad.reason == 'k4 must be in (0, 1), got 1.0'
        assert set_k4(0.6).successful
        assert _change(probe, node, 'configure') and _change(probe, node, 'activate')
        assert not set_k4(1.0).successful and set_k4(0.7).successful
    finally:
        assert stop(proc, signal.SIGINT) == 0


def test_a_deactivated_plant_stops_stepping_and_resumes_on_activation(probe):
    proc = start_node(PLANT, '-p', 'scenario:=step', '-p', 'start_delay:=0.2')
    node = '/roofbolter/plant'
    try:
        data = qos.data_qos()
        meas = probe.collect(RotationMeasurement, '/roofbolter/measured_speed', data)
        status = probe.collect(PlantStatus, '/roofbolter/plant_status', qos.latched_qos())
        pub = probe.create_publisher(ValveCommand, '/roofbolter/valve_command', data)

        def step(k):
            assert probe.spin_until(lambda: any(m.step == k for m in meas)), k
            pub.publish(ValveCommand(epoch=meas[-1].epoch, step=k, current=0.5))
        for k in range(3):
            step(k)
        assert probe.spin_until(lambda: any(m.step == 3 for m in meas))
        assert _change(probe, node, 'deactivate')
        assert probe.spin_until(lambda: status and status[-1].state
                                == PlantStatus.STATE_WAITING and status[-1].step == 3)
        pub.publish(ValveCommand(epoch=meas[-1].epoch, step=3, current=0.5))
        assert not probe.spin_until(lambda: any(m.step == 4 for m in meas), timeout=1.0)
        assert _change(probe, node, 'activate')
        assert probe.spin_until(lambda: status[-1].state == PlantStatus.STATE_RUNNING)
        step(3)
        assert probe.spin_until(lambda: any(m.step == 4 for m in meas))
    finally:
        assert stop(proc) == 0, output(proc)


def _change_by_id(probe, node, transition_id):
    """Send change_state with an id only (as a raw service client does); return success."""
    request = ChangeState.Request(transition=Transition(id=transition_id))
    for _ in range(6):
        response = _call(probe, ChangeState, node + '/change_state', request)
        if response is not None:
            return response.success
    raise AssertionError('no answer from %s/change_state' % node)


def test_invalid_transitions_are_refused_and_the_node_keeps_its_state(probe):
    proc = start_node(PLANT, '-p', 'scenario:=step', '-p', 'autostart:=false')
    try:
        node = '/roofbolter/plant'
        assert _state(probe, node) == 'unconfigured'
        assert not _change_by_id(probe, node, Transition.TRANSITION_ACTIVATE)
        assert not _change_by_id(probe, node, Transition.TRANSITION_DEACTIVATE)
        assert _change(probe, node, 'configure') and _state(probe, node) == 'inactive'
        # configure twice: by id and by label
        assert not _change_by_id(probe, node, Transition.TRANSITION_CONFIGURE)
        assert not _change(probe, node, 'configure')
        assert _state(probe, node) == 'inactive'
        assert _change(probe, node, 'activate') and _state(probe, node) == 'active'
        # activate when active; a shutdown id of another state
        assert not _change_by_id(probe, node, Transition.TRANSITION_ACTIVATE)
        assert not _change_by_id(probe, node, Transition.TRANSITION_UNCONFIGURED_SHUTDOWN)
        assert not _change_by_id(probe, node, 99)
        assert _state(probe, node) == 'active' and proc.poll() is None
        # the node still works: valid transitions go on
        assert _change(probe, node, 'deactivate') and _state(probe, node) == 'inactive'
        assert _change(probe, node, 'shutdown', proc)
        assert proc.wait(30) == 0
    finally:
        stop(proc)
    text = output(proc)
    assert 'Traceback' not in text and 'RCLError' not in text, text
    assert ("unable to start transition 'configure' (id 1) from current state 'inactive': "
            'refused') in text, text
    assert "unable to start transition 'activate' (id 3) from current state 'active'" in text


def test_invalid_transitions_mid_run_leave_the_lockstep_run_intact(probe):
    from roofbolter_msgs.msg import PlantTruth
    from rclpy.qos import HistoryPolicy
    keep_all = qos.data_qos()
    keep_all.history = HistoryPolicy.KEEP_ALL      # as the recorder: nothing evicted untaken
    truth = probe.collect(PlantTruth, '/roofbolter/plant_truth', keep_all)
    status = probe.collect(PlantStatus, '/roofbolter/plant_status', qos.latched_qos())
    from rosgraph_msgs.msg import Clock
    probe.collect(Clock, '/clock', qos.data_qos())
    ctrl = start_node(CONTROLLER, '-p', 'algorithm:=smc_ineso')
    # the probe is the recorder: the plant starts once its truth writer matched it
    plant = start_node(PLANT, '-p', 'scenario:=default', '-p', 'min_subscribers:=1',
                       '-p', 'min_recorders:=1')
    try:
        assert probe.spin_until(lambda: len(truth) > 100, 120.0), output(plant)
        for node in ('/roofbolter/plant', '/roofbolter/controller'):
            assert not _change_by_id(probe, node, Transition.TRANSITION_CONFIGURE)
            assert not _change_by_id(probe, node, Transition.TRANSITION_ACTIVATE)
            assert not _change(probe, node, 'activate')
            assert _state(probe, node) == 'active'
        assert probe.spin_until(lambda: any(s.state == PlantStatus.STATE_FINISHED
                                            for s in status), 180.0), output(plant)
        done = [s for s in status if s.state == PlantStatus.STATE_FINISHED][-1]
        assert done.step == done.total_steps == 10000
        assert probe.spin_until(lambda: len(truth) >= 10001, 30.0), (
            len(truth), sorted(set(range(10001)) - {t.step for t in truth})[:20])
        assert [t.step for t in truth] == list(range(10001))
    finally:
        codes = [stop(plant), stop(ctrl)]
    assert codes == [0, 0], (output(plant), output(ctrl))
    for text in (output(plant), output(ctrl)):
        assert 'Traceback' not in text, text
        assert text.count('unable to start transition') == 3, text
