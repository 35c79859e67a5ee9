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
Parameters of the hydraulic rotation drive (Eq. 1-6, Eq. 11; SI units) and their YAML file.

:class:`HydraulicParams` (frozen, validated) and :func:`load_params`, which reads
``config/hydraulics.yaml`` or another file of the same keys.
"""

import dataclasses
import os
from typing import Any
from typing import Dict
from typing import Optional
from typing import Tuple
from typing import Union

from roofbolter_plant.errors import ParameterError
from roofbolter_ros import yamlio as _yamlio


PACKAGE = 'roofbolter_plant'
"""This package's name: where :func:`package_file` finds its files once installed."""


def package_file(*parts: str) -> str:
    """Return the path of a file this package ships, e.g. ``('config', 'hydraulics.yaml')``."""
    return _yamlio.package_path(*parts, package=PACKAGE)


def default_params_path() -> str:
    """Path of the package's ``config/hydraulics.yaml``."""
    return package_file('config', 'hydraulics.yaml')


# name -> (unit, check); checks: 'pos' > 0, 'nonneg' >= 0, 'real' any finite
_FIELDS = {
    'D_m': ('m^3/rad', 'pos'),
    'C_tm': ('m^3/(s Pa)', 'nonneg'),
    'V_r': ('m^3', 'pos'),
    'beta': ('Pa', 'pos'),
    'J_t': ('kg m^2', 'pos'),
    'B_t': ('N m s/rad', 'nonneg'),
    'G_t': ('N m/rad', 'nonneg'),
    'C_d': ('dimensionless', 'pos'),
    'W': ('m', 'pos'),
    'rho': ('kg/m^3', 'pos'),
    'P_s': ('Pa', 'pos'),
    'k_v': ('m/A', 'pos'),
    'x_vmax': ('m', 'pos'),
    'i_max': ('A', 'pos'),
    'delta_l': ('A', 'real'),
    'delta_r': ('A', 'real'),
    'substeps': ('', 'int'),
    'speed_max': ('rad/s', 'pos'),
    'f_nominal': ('(rad/s^3)/A', 'pos'),
    'f_min': ('(rad/s^3)/A', 'pos'),
    'f_max': ('(rad/s^3)/A', 'pos'),
    'i_min': ('A', 'real'),
    'Delta_r': ('N m', 'real'),
    'load_speed_epsilon': ('rad/s', 'nonneg'),
    'p_nominal': ('Pa', 'nonneg'),
    'valve_time_constant': ('s', 'nonneg'),
    'valve_natural_frequency': ('rad/s', 'nonneg'),
    'valve_damping': ('dimensionless', 'pos'),
}
_OPTIONAL = ('i_min', 'Delta_r', 'load_speed_epsilon', 'p_nominal', 'valve_time_constant',
             'valve_natural_frequency', 'valve_damping')

MAX_VALVE_NATURAL_FREQUENCY = 1.0e5
"""Highest valve natural frequency a plant file may set (rad/s, 16 kHz)."""

MAX_VALVE_DAMPING = 100.0
"""Largest valve damping ratio a plant file may set (dimensionless)."""

MAX_VALVE_TIME_CONSTANT = 10.0
"""Longest valve time constant a plant file may set (s): a spool slower than this is no
proportional valve."""


@dataclasses.dataclass(frozen=True)
class HydraulicParams:
    """
    Physical parameters of the rotation system, Eq. 1-6 and Eq. 11 (all SI).

    Motor and load (Eq. 1-2):

    * ``D_m``     motor displacement (m^3/rad); cm^3/rev * 1e-6 / (2 pi)
    * ``C_tm``    motor leakage coefficient (m^3/(s Pa))
    * ``V_r``     oil volume of both motor chambers and lines (m^3)
    * ``beta``    effective bulk modulus of the oil, hoses included (Pa)
    * ``J_t``     total inertia at the motor shaft (kg m^2)
    * ``B_t``     total viscous damping (N m s/rad)
    * ``G_t``     total angular stiffness (N m/rad); 0 for a continuously rotating drill
    * ``Delta_r`` constant modelling-error torque of Eq. 2 (N m), default 0
    * ``load_speed_epsilon`` speed scale (rad/s) of the resistive load ``T_t tanh(omega/eps)``;
      0 (default) applies ``T_t`` as in Eq. 2 literally

    Valve (Eq. 3-6):

    * ``C_d``     discharge coefficient (dimensionless)
    * ``W``       area gradient of the spool (m)
    * ``rho``     oil density (kg/m^3)
    * ``P_s``     supply pressure = relief setting, constant (Pa)
    * ``k_v``     spool gain (m/A)
    * ``x_vmax``  maximum spool displacement (m)
    * ``i_max``   largest current (A); ``i_min`` the smallest (A, default ``-i_max``)
    * ``delta_l``, ``delta_r`` dead-zone boundaries (A), ``i_min < delta_l < 0 < delta_r < i_max``
    * ``valve_time_constant`` time constant of the spool's first-order lag (s), in
      [0, 10]; 0 (default) is the static valve of Eq. 5-6, the spool at the applied current's
      position at once.  With tau > 0 the spool stroke (the current that would hold it, A)
      follows the applied current, ``d stroke/dt = (i - stroke) / tau``, and the dead zone
      and saturation act on the stroke: ``x_v = spool_position(stroke)``.
    * ``valve_natural_frequency`` (rad/s, in [0, 1e5]) and ``valve_damping`` (dimensionless,
      in (0, 100], default 1): the second-order valve instead, ``stroke'' + 2 zeta omega
      stroke' + omega^2 stroke = omega^2 i``; 0 (default) is no second-order valve.  At most
      one of ``valve_time_constant`` and ``valve_natural_frequency`` may be > 0.

    Simulation and controller-facing numbers:

    * ``substeps``  RK4 sub-steps per :meth:`HydraulicPlant.step` call (count)
    * ``speed_max`` top of the plant's speed range (rad/s); setpoints must not exceed it
    * ``f_nominal`` nominal gain f of Eq. 11 ((rad/s^3)/A), evaluated at ``p_nominal`` (Pa)
    * ``f_min``, ``f_max`` range of f ((rad/s^3)/A) over the scenarios' pressures and
      +-20 % beta and k_v

    Construction validates every field and raises :class:`ParameterError` naming it.
    """

    D_m: float
    C_tm: float
    V_r: float
    beta: float
    J_t: float
    B_t: float
    G_t: float
    C_d: float
    W: float
    rho: float
    P_s: float
    k_v: float
    x_vmax: float
    i_max: float
    delta_l: float
    delta_r: float
    substeps: int
    speed_max: float
    f_nominal: float
    f_min: float
    f_max: float
    i_min: float = None  # type: ignore[assignment]  # None -> -i_max in __post_init__
    Delta_r: float = 0.0
    load_speed_epsilon: float = 0.0
    p_nominal: float = 0.0
    valve_time_constant: float = 0.0
    valve_natural_frequency: float = 0.0
    valve_damping: float = 1.0

    def __post_init__(self) -> None:
        if self.i_min is None and _yamlio.is_number(self.i_max):
            object.__setattr__(self, 'i_min', -float(self.i_max))
        for name, (unit, kind) in _FIELDS.items():
            value = getattr(self, name)
            if kind == 'int':
                value = _yamlio.check_int(value, name, ParameterError, low=1, high=100000)
            elif kind == 'pos':
                value = _yamlio.check_number(value, name, ParameterError, unit, low=0.0,
                                             low_open=True)
            elif kind == 'nonneg':
                value = _yamlio.check_number(value, name, ParameterError, unit, low=0.0)
            else:
                value = _yamlio.check_number(value, name, ParameterError, unit)
            object.__setattr__(self, name, value)
        _check(self.C_d <= 1.0, 'C_d', 'must be <= 1', self.C_d)
        _check(self.delta_l < 0.0, 'delta_l', 'must be < 0 A', self.delta_l)
        _check(self.delta_r > 0.0, 'delta_r', 'must be > 0 A', self.delta_r)
        _check(self.delta_r < self.i_max, 'delta_r',
               'must be < i_max = %g A' % self.i_max, self.delta_r)
        _check(self.i_min < self.delta_l, 'i_min',
               'must be < delta_l = %g A' % self.delta_l, self.i_min)
        _check(self.f_min <= self.f_nominal, 'f_min',
               'must be <= f_nominal = %g (rad/s^3)/A' % self.f_nominal, self.f_min)
        _check(self.f_nominal <= self.f_max, 'f_max',
               'must be >= f_nominal = %g (rad/s^3)/A' % self.f_nominal, self.f_max)
        _check(self.valve_time_constant <= MAX_VALVE_TIME_CONSTANT, 'valve_time_constant',
               'must be <= %g s' % MAX_VALVE_TIME_CONSTANT, self.valve_time_constant)
        _check(self.valve_natural_frequency <= MAX_VALVE_NATURAL_FREQUENCY,
               'valve_natural_frequency', 'must be <= %g rad/s' % MAX_VALVE_NATURAL_FREQUENCY,
               self.valve_natural_frequency)
        _check(self.valve_damping <= MAX_VALVE_DAMPING, 'valve_damping',
               'must be <= %g' % MAX_VALVE_DAMPING, self.valve_damping)
        _check(not (self.valve_time_constant > 0.0 and self.valve_natural_frequency > 0.0),
               'valve_natural_frequency', 'must be 0 when valve_time_constant = %g s > 0 (a '
               'first- or a second-order valve, not both)' % self.valve_time_constant,
               self.valve_natural_frequency)
        _check(self.p_nominal < self.P_s, 'p_nominal',
               'must be < P_s = %g Pa' % self.P_s, self.p_nominal)

    def replace(self, **changes: Any) -> 'HydraulicParams':
        """Return a copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    def as_dict(self) -> Dict[str, Any]:
        """All fields as a plain dict (YAML-able)."""
        return dataclasses.asdict(self)


def _check(ok, field, reason, value):
    if not ok:
        raise ParameterError('%s: %s, got %r' % (field, reason, value), field=field)


def field_names() -> Tuple[str, ...]:
    """Names of all HydraulicParams fields, required ones first."""
    return tuple(_FIELDS)


def load_params(source: Union[None, str, 'os.PathLike[str]', Dict[str, Any],
                              'HydraulicParams'] = None,
                overrides: Optional[Dict[str, Any]] = None) -> 'HydraulicParams':
    """
    Load and validate hydraulic parameters.

    ``source``: path of a YAML file (str or path-like), a dict of fields, an existing
    :class:`HydraulicParams`, or ``None`` for the package's ``config/hydraulics.yaml``.
    ``overrides``: optional dict of fields that replace the source's values.

    Unknown keys, missing required keys, wrong types and out-of-range values raise
    :class:`ParameterError` naming the field (and the file).

    Parameters
    ----------
    source : str, path-like, dict, HydraulicParams or None, optional
        The parameters (above).
    overrides : dict, optional
        Fields replacing the source's values.
    """
    origin = ''
    if source is None:
        source = default_params_path()
    if isinstance(source, HydraulicParams):
        data = source.as_dict()
    elif isinstance(source, dict):
        data = dict(source)
    elif isinstance(source, (str, os.PathLike)):
        origin = os.fspath(source)
        data = _yamlio.load_yaml(origin, ParameterError)
    else:
        raise ParameterError('source: must be a path, dict or HydraulicParams, got %s'
                             % type(source).__name__, field='source')
    required = [name for name in _FIELDS if name not in _OPTIONAL]
    try:
        _yamlio.check_mapping(data, '', ParameterError, source=origin,
                              required=required if overrides is None else (),
                              optional=tuple(_FIELDS))
        if overrides is not None:
            _yamlio.check_mapping(overrides, 'overrides', ParameterError, source=origin,
                                  optional=tuple(_FIELDS))
            data.update(overrides)
            _yamlio.check_mapping(data, '', ParameterError, source=origin,
                                  required=required, optional=tuple(_FIELDS))
        return HydraulicParams(**data)
    except ParameterError as err:
        if err.source or not origin:
            raise
        raise ParameterError(err.reason, field=err.field, source=origin) from None
