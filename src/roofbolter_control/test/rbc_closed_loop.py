"""Helpers shared by the roofbolter_control tests (closed loops on the hydraulic model)."""


def run_hydraulic(name, scenario, params=None, steps=None):
    """Run controller ``name`` (preset hydraulic) on HydraulicPlant with ``scenario``."""
    from roofbolter_control.controllers import make_controller
    from roofbolter_control.simulate import run_closed_loop
    from roofbolter_plant.hydraulics import HydraulicPlant

    c = make_controller(name, dict(params or {}, h=scenario.period), plant=scenario.params)
    plant = HydraulicPlant(scenario.params, x0=scenario.initial_state())
    return run_closed_loop(c, plant, scenario, steps or scenario.total_steps, scenario.period,
                           scenario.noise_std, scenario.seed)
