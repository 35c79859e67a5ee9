"""The controller node's preset rules: paper refused on the hydraulic plant, departures logged."""

import signal

from graph import output
from graph import start_node
from graph import stop
from graph import wait_for_text
from rcl_interfaces.srv import GetParameters

CONTROLLER = 'roofbolter_control.controller_node'


def _get(probe, *names):
    client = probe.create_client(GetParameters, '/roofbolter/controller/get_parameters')
    assert client.wait_for_service(timeout_sec=20.0)
    future = client.call_async(GetParameters.Request(names=list(names)))
    assert probe.spin_until(future.done, timeout=20.0)
    return future.result().values


def test_paper_preset_on_the_hydraulic_plant_is_refused_in_one_line(probe):
    proc = start_node(CONTROLLER, '-p', 'preset:=paper')
    assert proc.wait(30) == 2
    text = output(proc)
    errors = [line for line in text.splitlines() if 'controller_node: error:' in line]
    assert len(errors) == 1 and "preset 'paper'" in errors[0]
    assert 'force_preset:=true' in errors[0]
    assert 'Traceback' not in text


def test_forced_paper_preset_starts_and_logs_every_departure(probe):
    proc = start_node(CONTROLLER, '-p', 'preset:=paper', '-p', 'force_preset:=true')
    try:
        assert wait_for_text(proc, 'ready'), output(proc)
        text = output(proc)
        for name in ('k3:', 'lambda_max:', 'adaptation_form:', 'observer_method:',
                     'forced onto the hydraulic plant'):
            assert name in text, name
        k3, k4_form, lam, bw = _get(probe, 'k3', 'k4_form', 'lambda_max', 'ineso_bandwidth_max')
        assert (k3.double_value, k4_form.string_value) == (3.0, 'paper')
        assert (lam.double_value, bw.double_value) == (10.0, 0.0)     # 0 = automatic
    finally:
        assert stop(proc, signal.SIGINT) == 0


def test_paper_preset_drives_the_reduced_model_without_force(probe):
    proc = start_node(CONTROLLER, '-p', 'preset:=paper', '-p', 'plant_model:=reduced')
    try:
        assert wait_for_text(proc, 'ready'), output(proc)
        assert 'forced' not in output(proc)
    finally:
        assert stop(proc, signal.SIGINT) == 0


def test_design_config_is_read_only_and_plant_config_is_its_alias(probe, tmp_path):
    from roofbolter_plant.hydraulics import default_params_path
    path = str(tmp_path / 'nominal.yaml')
    with open(default_params_path(), encoding='utf-8') as src, open(path, 'w') as dst:
        dst.write(src.read())
    proc = start_node(CONTROLLER, '-p', 'plant_config:=%s' % path)
    try:
        assert wait_for_text(proc, 'ready'), output(proc)
        design, plant = _get(probe, 'design_config', 'plant_config')
        assert (design.string_value, plant.string_value) == ('', path)
        assert "preset 'hydraulic'" in output(proc) and 'k4_form:' in output(proc)
    finally:
        assert stop(proc, signal.SIGINT) == 0
    proc = start_node(CONTROLLER, '-p', 'design_config:=%s' % path,
                      '-p', 'plant_config:=/elsewhere.yaml')
    assert proc.wait(30) == 2
    assert 'differ: give one' in output(proc)
