"""The measurements behind DEVIATIONS.md: the small studies, the set-ups, the command."""

import math

import numpy as np
import pytest
from roofbolter_study import batch
from roofbolter_study import deviations


def test_td_sign_study_shows_the_printed_form_running_away_on_a_step_up():
    head, rows = deviations.study_td_sign()
    assert head == ('form', 'step', 'x_d1 at 20 s', 'max |x_d1|')
    by = {(r[0], r[1]): r for r in rows}
    assert by[('Han (default)', '+10')][2:] == ('10', '10')
    assert by[('literal', '+10')][2:] == ('-200', '200')       # as DEVIATIONS.md item 1 says


def test_reaching_bound_study_shows_the_overflow_of_the_literal_form():
    _, rows = deviations.study_reaching_bound()
    assert [r[0] for r in rows] == ['10', '400', '1e+06']
    assert rows[-1][2].startswith('OverflowError')
    assert math.isfinite(float(rows[-1][1]))


def test_scenario_runs_go_through_the_batch_loop_exactly():
    # the hydraulic set-up is batch.run_in_process on the scenario: the same indices
    scn = deviations.default_scenario('step').replace(duration=0.4)
    r, m = deviations.run_scenario('adrc', scn)
    ref = batch.run_in_process('adrc', scn)
    assert m == batch.indices(ref)
    assert set(deviations.SIGNALS) <= set(r) and len(r['f_hat']) == scn.total_steps


def test_a_failed_run_is_a_row_with_its_reason():
    scn = deviations.default_scenario('step').replace(duration=0.2)
    r, why = deviations.run_scenario('smc_ineso', scn, params={'literal_ineso': True})
    assert r is None and why.startswith('ObserverDivergenceError')
    label, failed, reason = deviations._row('x', r, why)
    assert (label, failed, reason) == ('x', 'failed', why)


def test_the_windup_scenario_holds_a_constant_load_and_steps_the_setpoint():
    scn = deviations.saturating_scenario()
    assert scn.total_steps == 2000 and scn.noise_std == 0.0
    assert {scn.load_torque_at(t) for t in (0.0, 1.0, 3.9)} == {250.0}
    assert [scn.setpoint_at(t) for t in (0.0, 1.998, 2.0)] == [73.0, 73.0, 40.0]


def test_reduced_runs_score_with_the_one_definition():
    r, m = deviations.run_reduced('pd_ileso', t_end=1.0)
    assert len(r['t']) == 500
    assert m == batch.indices(r)
    assert m['MEAE'] == pytest.approx(float(np.mean(np.abs(r['e']))), rel=1e-15)


def test_the_command_refuses_an_unknown_study(capsys):
    assert deviations.main(['nope']) == 2
    err = capsys.readouterr().err
    assert err.startswith("deviations: error: unknown study 'nope'; valid: td_sign")
    assert '\n' == err[-1] and err.count('\n') == 1
