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

"""
The parts of a drilling scenario (no ROS): strata, events, load model, initial state.

Frozen dataclasses (SI units, see each class), the per-step inputs :data:`StepInputs` and
the scenario file's limits and key lists.  :mod:`roofbolter_plant.scenario_parser` builds them
from YAML; :class:`roofbolter_plant.scenario.Scenario` evaluates them in time.
"""

import collections
import dataclasses
from typing import Optional

from roofbolter_plant.params import package_file


@dataclasses.dataclass(frozen=True)
class Stratum:
    """
    One rock stratum of Table 1.

    ``name``; ``thickness`` (m, > 0); ``pressure`` (Pa, the table's MPa * 1e6, >= 0);
    ``strength`` (dimensionless Protodyakonov f, >= 0); ``setpoint`` (rad/s, > 0);
    ``feed_rate`` (m/s, > 0) or None for the scenario's feed rate.
    """

    name: str
    thickness: float
    pressure: float
    strength: float
    setpoint: float
    feed_rate: Optional[float] = None


@dataclasses.dataclass(frozen=True)
class Event:
    """
    A disturbance event: ``name`` (e.g. 'jam', 'void'), ``start`` (s), ``duration`` (s, > 0).

    While ``start <= t < start + duration`` it adds ``torque`` (N m) to the load torque target
    and ``flow`` (m^3/s) to the flow disturbance.
    """

    name: str
    start: float
    duration: float
    torque: float = 0.0
    flow: float = 0.0

    @property
    def end(self) -> float:
        """End time (s), exclusive."""
        return self.start + self.duration


@dataclasses.dataclass(frozen=True)
class LoadModel:
    """
    Load torque of a stratum: ``T = T_0 + c_f * strength + c_p * pressure``.

    ``base_torque`` T_0 (N m), ``strength_coefficient`` c_f (N m per unit of Protodyakonov f),
    ``pressure_coefficient`` c_p (N m/Pa), ``time_constant`` tau (s) of the smoothing lag.
    """

    base_torque: float
    strength_coefficient: float
    pressure_coefficient: float
    time_constant: float

    def torque(self, stratum: 'Stratum') -> float:
        """Load torque target (N m) of ``stratum``."""
        return (self.base_torque + self.strength_coefficient * stratum.strength
                + self.pressure_coefficient * stratum.pressure)


@dataclasses.dataclass(frozen=True)
class InitialState:
    """
    Initial plant state and initial load torque.

    ``angle`` (rad), ``speed`` (rad/s), ``load_pressure`` (Pa, or None for the pressure that
    balances the initial load) and ``load_torque`` (N m, or None for the first segment's
    target, i.e. no initial transient); ``acceleration`` (rad/s^2, the reduced model's x3).
    """

    angle: float = 0.0
    speed: float = 0.0
    load_pressure: float = 0.0
    load_torque: Optional[float] = None
    acceleration: float = 0.0


StepInputs = collections.namedtuple('StepInputs', [
    't_start',                  # s
    't_end',                    # s
    'load_torque',              # N m at t_start
    'load_torque_end',          # N m at t_end
    'load_torque_rate',         # N m/s over the step
    'flow_disturbance',         # m^3/s, held
    'torque_disturbance',       # N m at t_start
    'torque_disturbance_end',   # N m at t_end
    'torque_disturbance_rate',  # N m/s over the step
    'beta_scale',               # dimensionless, held
])

MIN_PERIOD = 1e-6
"""Shortest control period h a scenario may set (s)."""

MAX_PERIOD = 1.0
"""Longest control period h a scenario may set (s)."""

MAX_STEPS = 10**9
"""Most control steps of a scenario, duration / h (count)."""

_TOP_REQUIRED = ('period', 'duration', 'seed', 'noise_std', 'feed_rate', 'load_model', 'strata')
_TOP_OPTIONAL = ('name', 'description', 'hydraulics', 'hydraulics_overrides', 'initial',
                 'events', 'setpoint_schedule', 'disturbances', 'drift', 'model', 'preset',
                 'reduced', 'input_delay')
MODELS = ('hydraulic', 'reduced')
"""Plant models a scenario can drive: Eq. 1-6 or Eq. 11."""
PRESETS = ('hydraulic', 'paper')
"""Controller presets a scenario can name (roofbolter_control.presets)."""
REPLACEABLE = ('noise_std', 'duration', 'seed', 'hydraulics', 'input_delay',
               'valve_time_constant')
"""Fields :meth:`Scenario.replace` can change."""


def scenarios_dir() -> str:
    """Directory of the package's scenario files."""
    return package_file('scenarios')
