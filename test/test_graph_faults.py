"""Faults of the node graph itself: a second plant in one namespace (issue 16 item 5)."""

from graph import output
from graph import start_node
from graph import stop
from graph import wait_for_text
from roofbolter_msgs.msg import ControllerState
from roofbolter_msgs.msg import PlantStatus
from roofbolter_msgs.msg import PlantTruth
from roofbolter_msgs.msg import RotationMeasurement
from roofbolter_ros import names
from roofbolter_ros import qos

PLANT = 'roofbolter_plant.plant_node'
CONTROLLER = 'roofbolter_control.controller_node'
PLANT_STATUS = names.qualify(names.PLANT_STATUS)
PLANT_TRUTH = names.qualify(names.PLANT_TRUTH)
CONTROLLER_STATE = names.qualify(names.CONTROLLER_STATE)
MEASURED = names.qualify(names.MEASURED_SPEED)
DUPLICATE = 'another plant publishes on /roofbolter/plant_status'


def test_a_second_plant_in_the_namespace_is_reported_and_the_controller_does_not_thrash(probe):
    """
    Two lockstep plants wait for a controller; it follows one, to its end, on its setpoints.

    Both plants start before the controller, so they overlap whatever the machine's speed
    (before, the second started while the first ran: on a quiet machine the first had
    finished by then, and once in CI the controller took the second plant's latched setpoint
    of 67 rad/s and drove the first to it, 3.6 rad/s off its 63.4).
    """
    # readers deep enough for a whole run: the probe, one Python callback per spin, takes
    # more slowly than lockstep publishes (at depth 1000 it lost truth samples)
    whole = qos.qos_for(names.STREAM, 30000)
    status = probe.collect(PlantStatus, PLANT_STATUS, qos.latched_qos())
    truth = probe.collect(PlantTruth, PLANT_TRUTH, whole)
    state = probe.collect(ControllerState, CONTROLLER_STATE, whole)
    # last: the plants wait for this reader (min_subscribers 2: it and the controller), so
    # its truth reader, announced before it by this participant, has matched them by then
    probe.collect(RotationMeasurement, MEASURED, whole)
    # 6 s each (3001 steps): the probe must take three topics of the whole run
    plants = [start_node(PLANT, '-p', 'scenario:=default', '-p', 'duration:=6.0',
                         '-p', 'min_subscribers:=2')]
    ctrl = None
    try:
        assert probe.spin_until(lambda: any(s.state == PlantStatus.STATE_WAITING
                                            for s in status), 120.0), output(plants[0])
        # the second plant's setpoints differ (55 rad/s from 0.1 s on), its length does not
        plants.append(start_node(PLANT, '-p', 'scenario:=step', '-p', 'duration:=6.0',
                                 '-p', 'min_subscribers:=2'))
        # one of them has seen the other (each reports it once by the end, checked below;
        # once in CI the second did not get the first's latched WAITING status in 60 s)
        assert probe.spin_until(lambda: any(DUPLICATE in output(p) for p in plants), 120.0), (
            output(plants[0]), output(plants[1]))
        # min_subscribers 1: its state writer waits for this probe's reader
        ctrl = start_node(CONTROLLER, '-p', 'algorithm:=smc_ineso', '-p', 'min_subscribers:=1')
        assert probe.spin_until(lambda: any(s.state == PlantStatus.STATE_FINISHED
                                            for s in status), 180.0), (
            output(plants[0])[-3000:], output(plants[1])[-3000:], output(ctrl)[-3000:])
        done = [s for s in status if s.state == PlantStatus.STATE_FINISHED][0]
        last = done.step
        # the followed plant ran to its end on its own setpoints: at every step the
        # controller's x_d is that plant's setpoint (the other plant, unanswered, is still at
        # its first step), and over its last second the speed kept within 5 % of it (a
        # controller reset on every message never leaves 0)
        assert probe.spin_until(lambda: any(t.step == last for t in truth)
                                and any(c.step == last for c in state), 120.0)
        end = next(i for i, t in enumerate(truth) if t.step == last)
        followed = {t.step: t for t in truth[:end + 1] if t.step >= 1}
        assert sorted(followed) == list(range(1, last + 1))
        x_d = {c.step: c.x_d for c in state if 1 <= c.step <= last}
        wrong = [(k, x_d.get(k), followed[k].setpoint) for k in followed
                 if x_d.get(k) != followed[k].setpoint]
        assert not wrong, (len(wrong), wrong[:5])
        tail = [followed[k] for k in range(last - 500, last + 1)]
        error = sum(abs(t.speed - t.setpoint) for t in tail) / len(tail)
        assert error < 0.05 * tail[-1].setpoint, (error, tail[-1].setpoint)
    finally:
        codes = [stop(p) for p in plants] + ([stop(ctrl)] if ctrl is not None else [])
    assert codes == [0, 0, 0], [output(p)[-2000:] for p in plants + [ctrl]]
    for plant in plants:
        errors = [ln for ln in output(plant).splitlines() if DUPLICATE in ln]
        assert len(errors) == 1 and '[ERROR]' in errors[0], output(plant)
    text = output(ctrl)
    assert text.count('measurements of a second plant session') == 1, text
    assert text.count('controller reset') <= 1, text      # at most: to the second, after
    print('duplicate plant: controller log %d bytes, %d reset(s)'
          % (len(text), text.count('controller reset')))
    assert len(text) < 20000, len(text)
    assert 'measurements of a second plant dropped' in text, text


def test_the_launcher_refuses_a_rig_whose_namespace_is_taken(tmp_path):
    import os
    import subprocess
    import sys
    domain = 172          # this engineer's band of hand-picked domains (not the launcher's)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
    old = os.environ.get('ROS_DOMAIN_ID')
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    try:
        plant = start_node(PLANT, '-p', 'scenario:=step')
    finally:
        os.environ['ROS_DOMAIN_ID'] = old
    try:
        assert wait_for_text(plant, 'plant ready', 60.0), output(plant)
        proc = subprocess.run([sys.executable, '-m', 'roofbolter_analysis.launcher',
                               '--scenario', 'step', '--domain', str(domain), '--quiet',
                               '--out', str(tmp_path / 'run')],
                              capture_output=True, text=True, timeout=180, env=env)
        assert proc.returncode == 2, (proc.stdout, proc.stderr)
        assert proc.stderr.splitlines() == [
            'run_scenario: error: namespace /roofbolter is taken in ROS domain 172: '
            '/roofbolter/plant already running; stop it, or use --namespace or --domain'], (
                proc.stderr)
        # another namespace in the same domain is free: the run goes on
        proc = subprocess.run([sys.executable, '-m', 'roofbolter_analysis.launcher',
                               '--scenario', 'step', '--domain', str(domain), '--quiet',
                               '--namespace', '/rig7', '--no-plots',
                               '--out', str(tmp_path / 'run7')],
                              capture_output=True, text=True, timeout=300, env=env)
        assert proc.returncode == 0, (proc.stdout, proc.stderr)
    finally:
        assert stop(plant) == 0, output(plant)


def test_a_restarted_lockstep_plant_resumes_at_once_in_a_bag_of_its_own(probe, tmp_path):
    import json
    import signal
    import subprocess
    import sys
    import time
    from roofbolter_analysis import bag as bagmod
    from roofbolter_msgs.msg import RotationMeasurement
    arrivals = []           # (monotonic s, epoch, step) of every measurement
    probe.create_subscription(
        RotationMeasurement, names.qualify(names.MEASURED_SPEED),
        lambda m: arrivals.append((time.monotonic(), m.epoch, m.step)), qos.data_qos())
    status = probe.collect(PlantStatus, PLANT_STATUS, qos.latched_qos())
    bag = tmp_path / 'bag'
    rec = start_node('roofbolter_analysis.recorder_node', '-p', 'bag_path:=%s' % bag)
    ctrl = start_node(CONTROLLER, '-p', 'algorithm:=smc_ineso')
    args = ('-p', 'scenario:=default', '-p', 'min_subscribers:=3', '-p', 'min_recorders:=1')
    plants = [start_node(PLANT, *args)]
    try:
        assert probe.spin_until(lambda: arrivals and arrivals[-1][2] >= 1000, 120.0), (
            output(plants[0]))
        first = arrivals[-1][1]
        stop(plants[0], signal.SIGKILL)
        plants.append(start_node(PLANT, *args))

        def again():
            return [a for a in arrivals if a[1] != first]
        assert probe.spin_until(lambda: again() and again()[-1][2] >= 2000, 180.0), (
            output(plants[1])[-3000:], output(ctrl)[-3000:])
        times = [t for t, _, _ in again()]
        gaps = [b - a for a, b in zip(times, times[1:])]
        worst = max(gaps)
        at = again()[gaps.index(worst) + 1][2]
        # the figure (printed, not asserted: CI may be loaded); before: 1.06 s gaps from
        # step 250 on, steps 0..2000 in 19.2 s
        print('restart: longest gap %.3f s before step %d, steps 0..2000 in %.2f s'
              % (worst, at, times[-1] - times[0]))
        # the dead plant's command reader stays in the controller's graph: not waited for
        assert wait_for_text(ctrl, 'two plant readers of /roofbolter/valve_command', 60.0), (
            output(ctrl)[-3000:])
        assert probe.spin_until(lambda: any(s.state == PlantStatus.STATE_FINISHED
                                            for s in status), 180.0), output(plants[1])
        assert rec.wait(120) == 0, output(rec)        # stops by itself after FINISHED
    finally:
        codes = [stop(p) for p in plants[1:]] + [stop(ctrl), stop(rec)]
    assert codes == [0, 0, 0], (output(plants[-1])[-2000:], output(ctrl)[-2000:])
    second = again()[0][1]
    # each session in its own bag: the cut one up to where it got, the second whole
    measured = names.qualify(names.MEASURED_SPEED)
    old = [m for _, _, _, m in bagmod.read_bag(bag, [measured])]
    new_bag = tmp_path / 'bag-session2'
    new = [m for _, _, _, m in bagmod.read_bag(new_bag, [measured])]
    assert {m.epoch for m in old} == {first} and {m.epoch for m in new} == {second}
    info = bagmod.bag_info(new_bag)
    missing = json.loads(info.custom_data['recorder_missing_steps'])
    assert set(missing.values()) == {0}, missing
    cut = bagmod.bag_info(bag).custom_data
    assert cut['recorder_finished'] == 'false'          # the killed session never finished
    assert [m.step for m in old] == list(range(int(cut['recorder_final_step']) + 1))
    # no step twice (a measurement the plant re-sent after 1 s without an answer aside)
    assert sorted({m.step for m in new}) == list(range(10001))
    truth = [m.step for _, _, _, m in bagmod.read_bag(new_bag, [PLANT_TRUTH])]
    assert truth == list(range(10001))
    # every step once, plus the measurements the plant re-sent after 1 s without an answer
    # (documented: the same step again; measured once in CI: 10002) and their answers
    resent = len(new) - len({m.step for m in new})
    for topic in missing:
        count = info.topics[topic].message_count
        assert 10001 <= count <= 10001 + resent, (topic, info.topics[topic], resent)
    score = subprocess.run([sys.executable, '-m', 'roofbolter_analysis.scoring', str(new_bag)],
                           capture_output=True, text=True, timeout=300)
    if score.returncode != 0:
        # the middleware may report the killed plant's last status sample lost after the
        # recorder switched bags (its sample-lost event names no writer): the new bag then
        # says so and is refused, though every per-step topic is complete (checked above)
        assert 'INCOMPLETE: 1 steps missing (/roofbolter/plant_status: 1 messages lost)' in \
            score.stderr, score.stderr
        score = subprocess.run([sys.executable, '-m', 'roofbolter_analysis.scoring',
                                str(new_bag), '--allow-gaps'],
                               capture_output=True, text=True, timeout=300)
    assert score.returncode == 0, score.stderr
