"""Helpers shared by the closed-loop tests (the hydraulic model through the one loop)."""


def run_hydraulic(name, scenario, params=None, steps=None):
    """
    Run controller ``name`` (preset hydraulic) on ``scenario`` through ``run_in_process``.

    ``steps``: run only the first ``steps`` control steps (the scenario cut to that
    duration). The result has the batch's arrays plus ``f_hat`` and ``x4_hat`` per step.
    """
    from roofbolter_study import batch

    if steps is not None:
        scenario = scenario.replace(duration=steps * scenario.period)
    return batch.run_in_process(name, scenario, preset='hydraulic', params=params,
                                signals=('f_hat', 'x4_hat'))
