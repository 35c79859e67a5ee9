"""bench_update: its figures for the controllers named, one-line errors for bad options."""

import pytest
from roofbolter_control import bench


def test_bench_prints_one_row_of_four_positive_figures_per_controller(capsys):
    assert bench.main(['--steps', '50', 'adrc', 'pd_ileso']) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split()[:3] == ['controller', 'median', 'us']
    rows = [line.split() for line in lines[1:]]
    assert [r[0] for r in rows] == ['adrc', 'pd_ileso']
    for _, median, p90, step_median, step_p90 in rows:
        assert 0.0 < float(median) <= float(p90)
        assert 0.0 < float(step_median) <= float(step_p90)


def test_time_steps_returns_one_sorted_time_per_stepper_step():
    times = bench.time_steps('adrc', steps=30)
    assert len(times) == 30 and times == sorted(times) and times[0] >= 0.0


def test_time_updates_returns_one_sorted_time_per_step():
    times = bench.time_updates('smc_ineso', steps=30)
    assert len(times) == 30 and times == sorted(times) and times[0] >= 0.0


@pytest.mark.parametrize('argv, text', [
    (['--steps', '0'], '--steps: must be >= 1, got 0'),
    (['--steps', '-3', 'adrc'], '--steps: must be >= 1, got -3'),
    (['--steps', '10', 'nope'], 'unknown controller(s) nope; valid: smc_ineso'),
])
def test_bad_options_exit_2_with_an_error_line(argv, text, capsys):
    with pytest.raises(SystemExit) as stop:
        bench.main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert 'bench_update: error: ' + text in err and 'Traceback' not in err
