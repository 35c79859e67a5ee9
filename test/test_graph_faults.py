"""Faults of the node graph itself: a second plant in one namespace (issue 16 item 5)."""

from graph import output
from graph import start_node
from graph import stop
from graph import wait_for_text
from roofbolter_msgs.msg import PlantStatus
from roofbolter_msgs.msg import PlantTruth
from roofbolter_ros import names
from roofbolter_ros import qos

PLANT = 'roofbolter_plant.plant_node'
CONTROLLER = 'roofbolter_control.controller_node'
PLANT_STATUS = names.qualify(names.PLANT_STATUS)
PLANT_TRUTH = names.qualify(names.PLANT_TRUTH)
DUPLICATE = 'another plant publishes on /roofbolter/plant_status'


def test_a_second_plant_in_the_namespace_is_reported_and_the_controller_does_not_thrash(probe):
    status = probe.collect(PlantStatus, PLANT_STATUS, qos.latched_qos())
    truth = probe.collect(PlantTruth, PLANT_TRUTH, qos.data_qos())
    ctrl = start_node(CONTROLLER, '-p', 'algorithm:=smc_ineso')
    first = start_node(PLANT, '-p', 'scenario:=default', '-p', 'min_subscribers:=1')
    plants = [first]
    try:
        assert probe.spin_until(lambda: any(s.state == PlantStatus.STATE_RUNNING
                                            for s in status), 120.0), output(first)
        epoch = [s for s in status if s.state == PlantStatus.STATE_RUNNING][0].epoch
        plants.append(start_node(PLANT, '-p', 'scenario:=default', '-p', 'min_subscribers:=1'))
        assert wait_for_text(plants[1], DUPLICATE, 60.0), output(plants[1])
        assert wait_for_text(first, DUPLICATE, 60.0), output(first)
        assert probe.spin_until(lambda: any(s.state == PlantStatus.STATE_FINISHED
                                            and s.epoch == epoch for s in status), 180.0), (
            output(first)[-3000:], output(ctrl)[-3000:])
        # the first plant ran to its end under control: the speed tracks its setpoint
        assert probe.spin_until(lambda: any(t.step == 10000 for t in truth), 30.0)
        last = [t for t in truth if t.step == 10000][0]
        assert abs(last.speed - last.setpoint) < 2.0, (last.speed, last.setpoint)
    finally:
        codes = [stop(p) for p in plants] + [stop(ctrl)]
    assert codes == [0, 0, 0], [output(p)[-2000:] for p in plants + [ctrl]]
    for plant in plants:
        errors = [ln for ln in output(plant).splitlines() if DUPLICATE in ln]
        assert len(errors) == 1 and '[ERROR]' in errors[0], output(plant)
    text = output(ctrl)
    assert text.count('measurements of a second plant session') == 1, text
    assert text.count('controller reset') <= 1, text      # at most: to the second, after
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
