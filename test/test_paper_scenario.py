"""The paper's setting (scenarios/paper.yaml, Eq. 11) through the real node graph."""

import math
import os
import subprocess
import sys

import pytest
from roofbolter_analysis import bag as bagmod
from roofbolter_analysis import compare
from roofbolter_analysis import launcher
from roofbolter_plant.scenario import Scenario
from roofbolter_study.batch import run_in_process
from roofbolter_study.runconfig import resolve_preset
from roofbolter_study.runconfig import RunConfig
import yaml

DURATION = 1.0
"""Seconds of the paper scenario a graph test runs (s): 500 steps, the start and the TD ramp."""


@pytest.fixture(scope='module')
def paper_run(tmp_path_factory):
    out = tmp_path_factory.mktemp('paper')
    return launcher.run(RunConfig(scenario='paper', duration=DURATION), out=str(out), quiet=True)


def test_run_scenario_paper_takes_the_paper_preset_and_completes(paper_run):
    assert paper_run['completed'], paper_run
    assert paper_run['scenario'] == 'paper'
    params = yaml.safe_load(open(os.path.join(paper_run['run_dir'], 'parameters.yaml')))
    assert params['preset'] == 'paper'
    assert params['scenario']['model'] == 'reduced'
    assert params['scenario']['total_steps'] == 500
    assert params['plant']['f_nominal'] == 1.0 and params['plant']['gain'] == 1.2
    assert params['controllers']['smc_ineso']['sigma'] == 1.0     # the paper's units
    assert paper_run['scores'].n == 501
    names = {os.path.basename(p) for p in paper_run['plots']}
    assert {'fig10_speed_estimates.png', 'fig10_acceleration_estimates.png',
            'fig10_disturbance_estimates.png'} <= names


def test_the_paper_graph_run_computes_what_the_in_process_loop_computes(paper_run):
    scenario = Scenario.load('paper').replace(duration=DURATION)
    ref = run_in_process('smc_ineso', scenario, preset='paper')
    recorded = [msg.current for _, _, _, msg in
                bagmod.read_bag(paper_run['bag'], topics=['/roofbolter/valve_command'])]
    assert recorded[:-1] == list(ref['current'])
    series = paper_run['scores'].series
    assert series['x2'][-1] == ref['final_speed']
    # the truth is Eq. 11's: gamma = jerk - f u, no load pressure or spool in the model
    truths = [msg for _, _, _, msg in
              bagmod.read_bag(paper_run['bag'], topics=['/roofbolter/plant_truth'])]
    last = truths[-1]
    assert math.isnan(last.load_pressure) and math.isnan(last.spool_position)
    assert last.total_disturbance == pytest.approx(last.jerk - last.gain_f * last.current,
                                                   abs=1e-12)
    assert last.stratum == 'coal' and last.setpoint == 5.0


def test_the_hydraulic_preset_on_the_paper_scenario_is_refused_before_anything_starts(
        tmp_path):
    proc = subprocess.run([sys.executable, '-m', 'roofbolter_analysis.launcher', '--scenario',
                           'paper', '--preset', 'hydraulic', '--out', str(tmp_path / 'r')],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr == (
        "run_scenario: error: scenario 'paper': preset 'hydraulic' cannot drive the reduced "
        "model Eq. 11 in paper units: use preset 'paper'\n")
    assert not (tmp_path / 'r').exists()


def test_the_paper_preset_on_the_hydraulic_plant_needs_force(tmp_path):
    proc = subprocess.run([sys.executable, '-m', 'roofbolter_analysis.launcher', '--scenario',
                           'step', '--preset', 'paper', '--out', str(tmp_path / 'r')],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.startswith("run_scenario: error: scenario 'step': preset 'paper' is ")
    assert len(proc.stderr.splitlines()) == 1
    assert resolve_preset(Scenario.load('step'), 'paper', force=True) == 'paper'
    assert resolve_preset(Scenario.load('step')) == 'hydraulic'


def test_compare_on_the_paper_scenario_writes_the_tables_beside_the_paper(tmp_path):
    out = str(tmp_path / 'report')
    runs = compare.build_report(out, scenario='paper', controllers=compare.SECTION_42,
                                quiet=True, duration=0.5)
    assert sorted(runs) == ['adrc', 'asmc', 'pd_ileso', 'smc_ineso']
    text = open(os.path.join(out, 'paper_tables.md')).read()
    assert "(scenario 'paper')" in text
    assert '## Table 4 (Section 4.2)' in text and '## Table 5 (Section 4.2)' in text
    assert 'Left out: Table 2 (no run of smc_ineso_lss' in text
    measured = runs['smc_ineso'].indices
    assert '| SMC-INESO | %.4f (' % measured['MAAE'] in text
    assert '2.6771 (1)' in text and '0.1785 (1)' in text
    summary = open(os.path.join(out, 'summary.md')).read()
    assert 'Observer estimates against the truth (Fig. 10)' in summary
    assert '| ASMC |' in summary
    params = yaml.safe_load(open(os.path.join(out, 'parameters.yaml')))
    assert params['preset'] == 'paper'
