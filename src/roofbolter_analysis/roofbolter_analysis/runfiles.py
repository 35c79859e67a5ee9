# Copyright 2025 Roofbolter control maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""Files a run leaves in its run directory besides the bag (no ROS import).

:func:`write_parameters` writes ``parameters.yaml``: the scenario, the plant and the
controllers' gains as the node builds them (used by ``run_scenario`` and ``compare``);
:func:`write_verdict` writes ``verdict.yaml``: the run's verdict (OK or DEGRADED, the
reasons, the missing/late/stale shares, timeouts and the longest gap).
"""

import json
from typing import Any, Dict, Iterable, Optional


def _yaml_value(v):
    if v is None:
        return 'null'
    if isinstance(v, bool):
        return 'true' if v else 'false'
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (int,)):
        return str(v)
    return json.dumps(str(v))


def write_parameters(path: str, scenario: Any, plant: Any, controllers: Iterable[str],
                     preset: str, overrides: Optional[Dict[str, Any]] = None,
                     design: Any = None) -> None:
    """
    Write the scenario, plant and controller parameters of a run or a report as YAML.

    Parameters
    ----------
    path : str
        The file to write (``parameters.yaml``).
    scenario : roofbolter_plant.scenario_parts.Scenario
        The scenario (period and duration in s).
    plant : roofbolter_plant.hydraulics.HydraulicParams
        The simulated plant's parameters (SI units).
    controllers : iterable of str
        The controllers' names.
    preset : str
        The gain preset, e.g. ``'hydraulic'``.
    overrides : dict of str to value, optional
        The gains set on the command line, applied to every controller listed.
    design : roofbolter_plant.hydraulics.HydraulicParams, optional
        The nominal plant the controllers are designed from when it is not the simulated
        ``plant`` (then written as ``design:``).
    """
    from roofbolter_control.factory import make_controller
    lines = ["# Parameters of this comparison (SI units; gains in the paper's units, scaled "
             'by sigma and speed_scale)', 'scenario:',
             '  name: %s' % _yaml_value(scenario.name),
             '  source: %s' % _yaml_value(scenario.source),
             '  model: %s' % _yaml_value(scenario.model),
             '  period: %r' % scenario.period, '  total_steps: %d' % scenario.total_steps,
             '  duration: %r' % scenario.duration, '  noise_std: %r' % scenario.noise_std,
             '  seed: %d' % scenario.seed,
             '  input_delay: %r' % getattr(scenario, 'input_delay', 0.0), 'plant:']
    for k, v in sorted(plant.as_dict().items()):
        lines.append('  %s: %s' % (k, _yaml_value(v)))
    if design is not None:
        lines.append('design:')
        for k, v in sorted(design.as_dict().items()):
            lines.append('  %s: %s' % (k, _yaml_value(v)))
    lines.append('preset: %s' % _yaml_value(preset))
    lines.append('controllers:')
    for name in controllers:
        lines.append('  %s:' % name)
        params = make_controller(name, params=overrides, preset=preset,
                                 plant=plant if design is None else design).params
        for k, v in sorted(params.items()):
            lines.append('    %s: %s' % (k, _yaml_value(v)))
    with open(path, 'w') as f:
        f.write('\n'.join(lines) + '\n')


def write_verdict(path: str, verdict: Any) -> None:
    """
    Write a run's verdict as YAML (``verdict.yaml`` in the run directory).

    Parameters
    ----------
    path : str
        The file to write.
    verdict : roofbolter_ros.verdict.Verdict
        The verdict; every field of its ``as_dict()`` (shares as fractions, ``period`` and
        ``longest_gap`` in s, counts of messages or steps).
    """
    lines = ['# Verdict of this run (roofbolter_ros.verdict): shares are fractions of the '
             'steps integrated, period and longest_gap in s']
    for key, value in verdict.as_dict().items():
        if isinstance(value, list):
            lines.append('%s: [%s]' % (key, ', '.join(_yaml_value(v) for v in value)))
        else:
            lines.append('%s: %s' % (key, _yaml_value(value)))
    with open(path, 'w') as f:
        f.write('\n'.join(lines) + '\n')
