"""batch prints the indices score computes from the node graph's bag of the same run."""

from roofbolter_analysis import launcher
from roofbolter_plant.scenario import Scenario
from roofbolter_study import batch


def test_batch_indices_equal_the_scores_of_the_graph_run(tmp_path):
    graph = launcher.run(scenario='step', controller='pd_ileso', out=str(tmp_path / 'run'),
                         quiet=True, plots=False)
    assert graph['completed']
    ref = batch.indices(batch.run_in_process('pd_ileso', Scenario.load('step')))
    scored = graph['scores'].indices
    assert graph['scores'].n == Scenario.load('step').total_steps + 1
    for key in batch.INDEX_KEYS:
        assert scored[key] == ref[key], key
