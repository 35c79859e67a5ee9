"""bench_scoring: the synthetic bag's counts, one-line errors for bad options."""

import pytest
from roofbolter_analysis import bench_scoring
from roofbolter_analysis import scoring


def test_the_synthetic_bag_holds_five_messages_a_step_and_scores_every_step(tmp_path):
    assert bench_scoring.write_synthetic_bag(tmp_path / 'bag', 40) == 200
    run = scoring.score_bag(tmp_path / 'bag')
    assert run.n == 40 and run.name == 'smc_ineso'


def test_bench_prints_the_figure_of_every_reader(tmp_path, capsys):
    assert bench_scoring.main(['--steps', '30', '--repeat', '1', '--keep',
                               str(tmp_path / 'kept')]) == 0
    out = capsys.readouterr().out
    assert '(150 messages, 30 steps)' in out
    assert out.count('messages/s') == 5 and 'score_bag' in out
    assert (tmp_path / 'kept').is_dir()


@pytest.mark.parametrize('argv, text', [
    (['--steps', '0'], '--steps: must be >= 1, got 0'),
    (['--repeat', '0'], '--repeat: must be >= 1, got 0'),
])
def test_bad_options_exit_2_with_an_error_line(argv, text, capsys):
    with pytest.raises(SystemExit) as stop:
        bench_scoring.main(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert 'bench_scoring: error: ' + text in err and 'Traceback' not in err
