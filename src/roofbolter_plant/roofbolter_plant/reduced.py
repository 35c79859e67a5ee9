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
Reduced model of the rotation system, Eq. 11 of the paper (no ROS).

::

    dx1/dt = x2,   dx2/dt = x3,   dx3/dt = f(t) u + gamma(t),   y = x2

``f`` and ``gamma`` are numbers or callables of time (s); :func:`make_profile` builds such
callables from YAML-able dicts.  This is the plant the controllers are designed for; it is
useful for unit tests of the controllers with a known ``f`` and ``gamma``, and it is the plant
of the ``paper`` scenario (``scenarios/paper.yaml``, the paper's setting in its own units):
there :class:`ReducedParams` says how the scenario's rock load sets ``f(t)`` and ``gamma(t)``
(see :meth:`roofbolter_plant.scenario.Scenario.reduced_gain_at`).
"""

import dataclasses
import math
from typing import Any
from typing import Callable
from typing import Dict
from typing import Iterable
from typing import Optional
from typing import Sequence
from typing import Tuple
from typing import Union

from roofbolter_plant.errors import ParameterError
from roofbolter_ros import yamlio as _yamlio

#: A profile: a callable of time t (s) -> float (the unit of what it describes).
Profile = Callable[[float], float]
#: The exception class a parser raises: called as ``error_class(message, field=, source=)``.
ErrorClass = Callable[..., Exception]


def chain_rk4(x1: float, x2: float, x3: float, c1: float, c2: float, c4: float,
              h: float) -> Tuple[float, float, float]:
    """
    One RK4 sub-step of ``h`` (s) of the chain Eq. 11 (the one definition).

    ``x1' = x2, x2' = x3, x3' = c``: ``c1``, ``c2``, ``c4`` (rad/s^3) are ``f u + gamma`` at the
    start, the middle and the end of the sub-step (the stage values of c do not depend on the
    state).  :class:`ReducedPlant` and the study engine's compiled loop both call it.
    Returns ``(x1 rad, x2 rad/s, x3 rad/s^2)``.

    Parameters
    ----------
    x1, x2, x3 : float
        The state at the start (rad, rad/s, rad/s^2).
    c1, c2, c4 : float
        ``f u + gamma`` at the start, the middle and the end (rad/s^3).
    h : float
        The sub-step (s).
    """
    k10, k11, k12 = x2, x3, c1
    k20, k21, k22 = x2 + 0.5 * h * k11, x3 + 0.5 * h * k12, c2
    k30, k31, k32 = x2 + 0.5 * h * k21, x3 + 0.5 * h * k22, c2
    k40, k41, k42 = x2 + h * k31, x3 + h * k32, c4
    x1 += h / 6.0 * (k10 + 2.0 * (k20 + k30) + k40)
    x2 += h / 6.0 * (k11 + 2.0 * (k21 + k31) + k41)
    x3 += h / 6.0 * (k12 + 2.0 * (k22 + k32) + k42)
    return x1, x2, x3


class ReducedPlant:
    """
    Triple integrator of Eq. 11: ``x1' = x2, x2' = x3, x3' = f(t) u + gamma(t)``.

    Units as in the full plant: x1 (rad), x2 (rad/s), x3 (rad/s^2), u (A, the dead-zone-free
    current), f ((rad/s^3)/A), gamma (rad/s^3).  :meth:`step` holds ``u`` over ``dt``.  With
    constant ``f`` and ``gamma`` it integrates exactly (``c = f u + gamma``)::

        x3 += c dt,  x2 += x3 dt + c dt^2 / 2,  x1 += x2 dt + x3 dt^2 / 2 + c dt^3 / 6

    (old x2, x3 on the right); otherwise RK4 with ``substeps`` sub-steps per step, ``f`` and
    ``gamma`` evaluated at the stage times.

    ``load_torque`` (optional callable of t, N m) is only reported (:attr:`load_torque`,
    the rock load a scenario derived ``gamma`` from); Eq. 11 has no load pressure and no
    spool, so :attr:`load_pressure` and :attr:`spool_position` are NaN (not modelled).

    Parameters
    ----------
    f : float or callable, optional
        The gain ((rad/s^3)/A), a constant or a profile of t (s).
    gamma : float or callable, optional
        The disturbance (rad/s^3), likewise.
    x0 : sequence of float, optional
        The initial state (rad, rad/s, rad/s^2).
    substeps : int, optional
        The RK4 sub-steps per step.
    load_torque : callable, optional
        The load torque profile (N m), reported only.
    """

    def __init__(self, f: Union[float, Profile] = 1.0, gamma: Union[float, Profile] = 0.0,
                 x0: Sequence[float] = (0.0, 0.0, 0.0), substeps: int = 1,
                 load_torque: Optional[Profile] = None) -> None:
        self._f = _as_profile(f, 'f')
        self._gamma = _as_profile(gamma, 'gamma')
        self._load = load_torque
        self._constant = isinstance(self._f, Constant) and isinstance(self._gamma, Constant)
        self._substeps = _yamlio.check_int(substeps, 'substeps', ParameterError, low=1)
        self._x0 = _check_x0(x0)
        self.reset()

    def reset(self, x0: Optional[Sequence[float]] = None) -> None:
        """Return to ``x0`` (or the constructor's), time 0 s, u = 0 A."""
        self._x1, self._x2, self._x3 = self._x0 if x0 is None else _check_x0(x0)
        self._time = 0.0
        self._u = 0.0

    def step(self, u: float, dt: float, start: Optional[float] = None) -> None:
        """
        Advance by ``dt`` (s, >= 0) with the input ``u`` (A) held; NaN/inf raise ValueError.

        ``start`` (s): the time the step starts at (a scenario passes ``k h``, so the profiles
        are evaluated at exact step times, not at a sum of periods); default the plant's clock.

        Parameters
        ----------
        u : float
            The input (A), held.
        dt : float
            The step (s, >= 0).
        start : float, optional
            The time the step starts at (s).
        """
        if not (math.isfinite(u) and math.isfinite(dt)):
            raise ValueError('ReducedPlant.step: u and dt must be finite, got %r, %r' % (u, dt))
        if dt < 0.0:
            raise ValueError('ReducedPlant.step: dt must be >= 0 s, got %r' % dt)
        if start is not None:
            if not math.isfinite(start):
                raise ValueError('ReducedPlant.step: start must be finite, got %r' % start)
            self._time = float(start)
        u = float(u)
        dt = float(dt)
        self._u = u
        if self._constant:
            c = self._f(0.0) * u + self._gamma(0.0)
            x2, x3 = self._x2, self._x3
            self._x1 += x2 * dt + x3 * dt * dt / 2.0 + c * dt ** 3 / 6.0
            self._x2 += x3 * dt + c * dt * dt / 2.0
            self._x3 += c * dt
        else:
            f, g = self._f, self._gamma
            h = dt / self._substeps
            t = self._time
            x1, x2, x3 = self._x1, self._x2, self._x3
            for _ in range(self._substeps):
                x1, x2, x3 = chain_rk4(x1, x2, x3, f(t) * u + g(t),
                                       f(t + 0.5 * h) * u + g(t + 0.5 * h),
                                       f(t + h) * u + g(t + h), h)
                t += h
            self._x1, self._x2, self._x3 = x1, x2, x3
        self._time += dt

    @property
    def state(self) -> Tuple[float, float, float]:
        """``(x1 rad, x2 rad/s, x3 rad/s^2)``."""
        return (self._x1, self._x2, self._x3)

    @property
    def time(self) -> float:
        """Simulated time t (s)."""
        return self._time

    @property
    def angle(self) -> float:
        """x1 (rad)."""
        return self._x1

    @property
    def speed(self) -> float:
        """x2 = y (rad/s)."""
        return self._x2

    @property
    def acceleration(self) -> float:
        """x3 (rad/s^2)."""
        return self._x3

    @property
    def jerk(self) -> float:
        """dx3/dt = f u + gamma at the current time (rad/s^3)."""
        return self.gain_f * self._u + self.total_disturbance

    @property
    def current(self) -> float:
        """Input u held over the last step (A)."""
        return self._u

    @property
    def gain_f(self) -> float:
        """Gain f at the current time ((rad/s^3)/A)."""
        return self._f(self._time)

    @property
    def total_disturbance(self) -> float:
        """Total disturbance gamma at the current time (rad/s^3)."""
        return self._gamma(self._time)

    @property
    def load_torque(self) -> float:
        """Rock load torque the disturbance was derived from (N m); NaN if none was given."""
        return math.nan if self._load is None else self._load(self._time)

    @property
    def load_pressure(self) -> float:
        """Not modelled by Eq. 11: NaN (Pa)."""
        return math.nan

    @property
    def spool_position(self) -> float:
        """Not modelled by Eq. 11: NaN (m)."""
        return math.nan


@dataclasses.dataclass(frozen=True)
class ReducedParams:
    """
    The reduced plant of a scenario (``reduced:`` in a scenario file), in the paper's units.

    How the rock load of the scenario sets Eq. 11 (T the scenario's smoothed load torque plus
    its torque disturbance Delta_r, N m; b(t) its ``drift.beta`` multiplier)::

        f(t)     = gain * b(t) * sqrt(1 - T(t) / stall_torque)     (gain * b(t) if no stall)
        gamma(t) = disturbance_offset - disturbance_per_torque * T(t)

    the load terms of the paper's f (which goes with beta sqrt(P_s - P_L), P_L = T / D_m) and
    gamma (-(4 beta C_tm / (V_r J_t)) (T_t + Delta_r)); the state terms of gamma (x1, x2, x3)
    are left out, gamma is a signal of time as in the paper's Fig. 6.

    Fields: ``gain`` ((rad/s^3)/A, > 0), ``stall_torque`` (N m, > 0, or None),
    ``disturbance_per_torque`` ((rad/s^3)/(N m)), ``disturbance_offset`` (rad/s^3),
    ``f_nominal`` ((rad/s^3)/A, the gain a controller designed for this plant assumes),
    ``i_min`` < 0 < ``i_max`` (A, the input range; outside it a command saturates),
    ``speed_max`` (rad/s, > 0, the largest setpoint), ``substeps`` (RK4 sub-steps per step).
    """

    gain: float
    stall_torque: Optional[float]
    disturbance_per_torque: float
    disturbance_offset: float
    f_nominal: float
    i_min: float
    i_max: float
    speed_max: float
    substeps: int = 1

    _REQUIRED = ('gain', 'stall_torque', 'disturbance_per_torque', 'disturbance_offset',
                 'f_nominal', 'i_max', 'speed_max')
    _OPTIONAL = ('i_min', 'substeps')

    @classmethod
    def from_dict(cls, data: Dict[str, Any], field: str = 'reduced',
                  error_class: ErrorClass = ParameterError,
                  source: str = '') -> 'ReducedParams':
        """
        Validate a YAML mapping; errors raise ``error_class`` naming ``field.key``.

        Parameters
        ----------
        data : dict
            The mapping.
        field : str, optional
            Its name in the messages.
        error_class : type, optional
            The exception raised.
        source : str, optional
            The file it came from (in the messages).
        """
        _yamlio.check_mapping(data, field, error_class, source, required=cls._REQUIRED,
                              optional=cls._OPTIONAL)

        def number(key, unit, **bounds):
            return _yamlio.check_number(data[key], '%s.%s' % (field, key), error_class, unit,
                                        source, **bounds)

        stall = data['stall_torque']
        i_max = number('i_max', 'A', low=0.0, low_open=True)
        i_min = -i_max
        if data.get('i_min') is not None:
            i_min = _yamlio.check_number(data['i_min'], field + '.i_min', error_class, 'A',
                                         source, high=0.0, high_open=True)
        return cls(
            gain=number('gain', '(rad/s^3)/A', low=0.0, low_open=True),
            stall_torque=None if stall is None else number('stall_torque', 'N m', low=0.0,
                                                           low_open=True),
            disturbance_per_torque=number('disturbance_per_torque', '(rad/s^3)/(N m)'),
            disturbance_offset=number('disturbance_offset', 'rad/s^3'),
            f_nominal=number('f_nominal', '(rad/s^3)/A', low=0.0, low_open=True),
            i_min=i_min, i_max=i_max,
            speed_max=number('speed_max', 'rad/s', low=0.0, low_open=True),
            substeps=_yamlio.check_int(data.get('substeps', 1), field + '.substeps',
                                       error_class, source, low=1, high=1000))

    def as_dict(self) -> Dict[str, Any]:
        """All fields as a plain dict (YAML-able)."""
        return dataclasses.asdict(self)


def _check_x0(x0):
    values = tuple(float(v) for v in x0)
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ValueError('x0 must be 3 finite numbers (x1, x2, x3), got %r' % (x0,))
    return values


def _as_profile(value, name):
    if callable(value):
        return value
    return Constant(_yamlio.check_number(value, name, ParameterError))


# ---------------------------------------------------------------------------------------------
# profiles: callables of time t (s) -> float, built from YAML-able specs


class Constant:
    """``value`` for all t."""

    def __init__(self, value: float) -> None:
        self.value = value

    def __call__(self, t: float) -> float:
        """Return the value at ``t`` (s)."""
        return self.value

    def __repr__(self) -> str:
        return 'Constant(%r)' % self.value


class Step:
    """
    ``before`` for t < ``time``, ``after`` from ``time`` (s) on.

    Parameters
    ----------
    time : float
        The switch time (s).
    before, after : float
        The values before and from it.
    """

    def __init__(self, time: float, before: float, after: float) -> None:
        self.time, self.before, self.after = time, before, after

    def __call__(self, t: float) -> float:
        """Return the value at ``t`` (s)."""
        return self.after if t >= self.time else self.before

    def __repr__(self) -> str:
        return 'Step(time=%r, before=%r, after=%r)' % (self.time, self.before, self.after)


class Sine:
    """
    ``offset + amplitude sin(2 pi frequency t + phase)``; frequency in Hz, phase in rad.

    Parameters
    ----------
    amplitude, frequency, phase, offset : float
        As above (phase and offset optional, 0).
    """

    def __init__(self, amplitude: float, frequency: float, phase: float = 0.0,
                 offset: float = 0.0) -> None:
        self.amplitude, self.frequency = amplitude, frequency
        self.phase, self.offset = phase, offset
        self._omega = 2.0 * math.pi * frequency

    def __call__(self, t: float) -> float:
        """Return the value at ``t`` (s)."""
        return self.offset + self.amplitude * math.sin(self._omega * t + self.phase)

    def __repr__(self) -> str:
        return 'Sine(amplitude=%r, frequency=%r, phase=%r, offset=%r)' % (
            self.amplitude, self.frequency, self.phase, self.offset)


class Ramp:
    """
    ``initial`` until ``start`` (s), then rising at ``slope`` (unit/s) until ``end`` (s).

    Parameters
    ----------
    start, slope, initial, end : float
        As above (initial optional, 0; end optional, never).
    """

    def __init__(self, start: float, slope: float, initial: float = 0.0,
                 end: float = math.inf) -> None:
        self.start, self.slope, self.initial, self.end = start, slope, initial, end

    def __call__(self, t: float) -> float:
        """Return the value at ``t`` (s)."""
        return self.initial + self.slope * (min(max(t, self.start), self.end) - self.start)

    def __repr__(self) -> str:
        return 'Ramp(start=%r, slope=%r, initial=%r, end=%r)' % (
            self.start, self.slope, self.initial, self.end)


class Pulse:
    """
    ``base + value`` for ``start <= t < start + duration`` (s), ``base`` otherwise.

    Parameters
    ----------
    start, duration, value, base : float
        As above (base optional, 0).
    """

    def __init__(self, start: float, duration: float, value: float,
                 base: float = 0.0) -> None:
        self.start, self.duration, self.value, self.base = start, duration, value, base
        self._end = start + duration

    def __call__(self, t: float) -> float:
        """Return the value at ``t`` (s)."""
        return self.base + self.value if self.start <= t < self._end else self.base

    def __repr__(self) -> str:
        return 'Pulse(start=%r, duration=%r, value=%r, base=%r)' % (
            self.start, self.duration, self.value, self.base)


class Sum:
    """Sum of the terms' values."""

    def __init__(self, terms: Iterable[Profile]) -> None:
        self.terms = tuple(terms)

    def __call__(self, t: float) -> float:
        """Return the value at ``t`` (s)."""
        return sum(term(t) for term in self.terms)

    def __repr__(self) -> str:
        return 'Sum(%r)' % (self.terms,)


# type -> (class, required keys, optional keys with defaults)
_PROFILE_TYPES = {
    'constant': (Constant, ('value',), {}),
    'step': (Step, ('time', 'before', 'after'), {}),
    'sine': (Sine, ('amplitude', 'frequency'), {'phase': 0.0, 'offset': 0.0}),
    'ramp': (Ramp, ('start', 'slope'), {'initial': 0.0, 'end': math.inf}),
    'pulse': (Pulse, ('start', 'duration', 'value'), {'base': 0.0}),
}


def make_profile(spec: Union[float, Dict[str, Any]], name: str = 'profile',
                 error_class: ErrorClass = ParameterError, source: str = '') -> Profile:
    """
    Build a callable ``t (s) -> float`` from a YAML-able spec.

    ``spec`` is a number (constant) or a dict with ``type`` and its keys:

    * ``constant``: ``value``
    * ``step``: ``time`` (s), ``before``, ``after``
    * ``sine``: ``amplitude``, ``frequency`` (Hz, >= 0), ``phase`` (rad, 0), ``offset`` (0)
    * ``ramp``: ``start`` (s), ``slope`` (unit/s), ``initial`` (0), ``end`` (s, never)
    * ``pulse``: ``start`` (s), ``duration`` (s, > 0), ``value``, ``base`` (0)
    * ``sum``: ``terms``, a list of specs

    The unit of the values is the unit of whatever the profile describes.  Errors raise
    ``error_class`` naming the field, e.g. ``profile.terms[1].frequency: must be >= 0 Hz``.

    Parameters
    ----------
    spec : float or dict
        The spec (above).
    name : str, optional
        Its field name in the messages.
    error_class : type, optional
        The exception raised.
    source : str, optional
        The file it came from (in the messages).
    """
    if _yamlio.is_number(spec):
        return Constant(_yamlio.check_number(spec, name, error_class, source=source))
    if not isinstance(spec, dict):
        raise error_class('%s: must be a number or a mapping with a type, got %s %r'
                          % (name, type(spec).__name__, spec), field=name, source=source)
    kind = spec.get('type')
    if kind == 'sum':
        _yamlio.check_mapping(spec, name, error_class, source, required=('type', 'terms'))
        terms = spec['terms']
        if not isinstance(terms, list) or not terms:
            raise error_class('%s.terms: must be a non-empty list of profiles, got %r'
                              % (name, terms), field=name + '.terms', source=source)
        return Sum(make_profile(term, '%s.terms[%d]' % (name, k), error_class, source)
                   for k, term in enumerate(terms))
    if kind not in _PROFILE_TYPES:
        raise error_class('%s.type: must be one of %s, got %r'
                          % (name, ', '.join(sorted(list(_PROFILE_TYPES) + ['sum'])), kind),
                          field=name + '.type', source=source)
    cls, required, optional = _PROFILE_TYPES[kind]
    _yamlio.check_mapping(spec, name, error_class, source, required=('type',) + required,
                          optional=tuple(optional))
    values = dict(optional)
    for key in required + tuple(optional):
        if key not in spec:
            continue
        field = '%s.%s' % (name, key)
        if key == 'end' and spec[key] is None:
            continue
        if key == 'frequency':
            values[key] = _yamlio.check_number(spec[key], field, error_class, 'Hz', source,
                                               low=0.0)
        elif key == 'duration':
            values[key] = _yamlio.check_number(spec[key], field, error_class, 's', source,
                                               low=0.0, low_open=True)
        else:
            values[key] = _yamlio.check_number(spec[key], field, error_class, '', source)
    if kind == 'ramp' and values['end'] < values['start']:
        raise error_class('%s.end: must be >= start = %g s, got %g'
                          % (name, values['start'], values['end']),
                          field=name + '.end', source=source)
    return cls(**values)
