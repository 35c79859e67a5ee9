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
Classical loop margins: the loop gain identified at the plant input, margins by python-control.

The loop is broken at the plant input and excited there; the identified loop gain gives
the classical gain, phase and delay margins of a controller at an operating point.

Details: docs/modules.md, ``roofbolter_study.loopgain``.
"""

import copy
import dataclasses
import math
from typing import Any, Callable, List, Optional, Sequence, Tuple, Union

import numpy as np

from roofbolter_plant.scenario import make_plant
from roofbolter_plant.scenario import simulate_step
from roofbolter_plant.scenario import step_inputs
from roofbolter_study.scalar_loop import prepare
from roofbolter_study.scalar_loop import Run


class LoopGainError(ValueError):
    """An identification request is invalid, or the loop failed during it; one line."""


@dataclasses.dataclass(frozen=True)
class Excitation:
    """
    The injected multisine.

    ``amplitude`` (A, peak of the sum, > 0); ``resolution_hz`` (Hz, the period of the signal
    is ``1 / resolution_hz``); ``f_low`` / ``f_high`` (Hz) the band, ``count`` frequencies
    log-spaced in it, rounded to distinct multiples of ``resolution_hz`` below Nyquist;
    ``settle_periods`` periods run before the ``periods`` that are analysed;
    ``max_distortion`` the largest share of the response's power allowed outside the injected
    frequencies (:func:`distortion`; above it the point is refused, not measured).
    """

    amplitude: float = 0.05
    resolution_hz: float = 1.0
    f_low: float = 1.0
    f_high: float = 200.0
    count: int = 30
    settle_periods: int = 1
    periods: int = 2
    max_distortion: float = 0.5

    def bins(self, h: float) -> np.ndarray:
        """Return the injected frequencies as integer multiples of ``resolution_hz``."""
        n = self.samples_per_period(h)
        if not (self.amplitude > 0.0 and math.isfinite(self.amplitude)):
            raise LoopGainError('amplitude: must be a finite number > 0 A, got %r'
                                % (self.amplitude,))
        if not 0.0 < self.f_low < self.f_high:
            raise LoopGainError('band: need 0 < f_low < f_high (Hz), got %r, %r'
                                % (self.f_low, self.f_high))
        nyquist = n // 2 - 1
        ks = np.unique(np.rint(np.geomspace(self.f_low, self.f_high, self.count)
                               / self.resolution_hz).astype(int))
        ks = ks[(ks >= 1) & (ks <= nyquist)]
        if ks.size < 3:
            raise LoopGainError('band: fewer than 3 frequencies between %g and %g Hz at %g Hz '
                                'resolution below Nyquist' % (self.f_low, self.f_high,
                                                              self.resolution_hz))
        return ks

    def samples_per_period(self, h: float) -> int:
        """Return the steps in one period of the signal (``1 / (resolution_hz h)``, whole)."""
        if not (self.resolution_hz > 0.0 and math.isfinite(self.resolution_hz)):
            raise LoopGainError('resolution_hz: must be > 0 Hz, got %r' % (self.resolution_hz,))
        n = 1.0 / (self.resolution_hz * h)
        if abs(n - round(n)) > 1e-9 * n or round(n) < 8:
            raise LoopGainError('resolution_hz: 1 / (resolution h) must be a whole number of '
                                'steps >= 8, got %.6g' % n)
        if self.periods < 1 or self.settle_periods < 0:
            raise LoopGainError('periods >= 1 and settle_periods >= 0 are needed')
        return int(round(n))

    def signal(self, h: float) -> Tuple[np.ndarray, np.ndarray]:
        """Return ``(bins, one period of d_k in A)``: equal amplitudes, Schroeder phases."""
        ks = self.bins(h)
        n = self.samples_per_period(h)
        m = ks.size
        phases = -np.pi * np.arange(m) * (np.arange(m) + 1) / m
        t = np.arange(n)
        d = np.zeros(n)
        for k, phi in zip(ks, phases):
            d += np.cos(2.0 * np.pi * k * t / n + phi)
        return ks, d * (self.amplitude / np.max(np.abs(d)))


def fourier(x: np.ndarray, ks: np.ndarray, n: int) -> np.ndarray:
    """
    Return the DFT coefficients of ``x`` (whole periods of ``n`` samples) at bins ``ks``.

    Parameters
    ----------
    x : numpy.ndarray
        The samples.
    ks : numpy.ndarray
        The bins.
    n : int
        The samples of one period.
    """
    periods = x.size // n
    x = x[:periods * n]
    t = np.arange(x.size)
    return np.array([np.dot(x, np.exp(-2j * np.pi * k * t / n)) for k in ks]) / x.size


def identify(loop: Callable[[float], Tuple[float, float]], h: float,
             excitation: Excitation) -> Tuple[np.ndarray, np.ndarray, float]:
    """
    Identify the loop gain of a loop broken at the plant input.

    Parameters
    ----------
    loop : callable
        ``loop(d) -> (i, v)``: one control step with ``d`` (A) added at the plant input;
        returns the current ``i`` (A) the loop delivered to the break point (the controller's
        answer after any delay line) and what the plant received ``v = i + d`` (A, after the
        plant's own saturation).
    h : float
        Control period (s).
    excitation : Excitation
        The signal.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray, float)
        The frequencies (rad/s), ``L(j w)`` (complex, dimensionless) and the response's
        :func:`distortion` (dimensionless, 0 for a linear loop).

    Raises
    ------
    LoopGainError
        The response is not finite, or its distortion is above ``excitation.max_distortion``.
    """
    ks, period = excitation.signal(h)
    n = period.size
    total = (excitation.settle_periods + excitation.periods) * n
    i = np.empty(total)
    v = np.empty(total)
    for k in range(total):
        i[k], v[k] = loop(float(period[k % n]))
    start = excitation.settle_periods * n
    current = fourier(i[start:], ks, n)
    plant_input = fourier(v[start:], ks, n)
    if not (np.all(np.isfinite(current)) and np.all(np.abs(plant_input) > 0.0)):
        raise LoopGainError('the loop did not respond finitely to the excitation')
    ratio = distortion(i[start:], ks, n)
    if ratio > excitation.max_distortion:
        raise LoopGainError("the response is not the loop's answer to the excitation: %.3g "
                            'of its power lies outside the injected frequencies (limit '
                            'cycle or strong nonlinearity; at most %g)'
                            % (ratio, excitation.max_distortion))
    return 2.0 * np.pi * ks / (n * h), -current / plant_input, ratio


def distortion(x: np.ndarray, ks: np.ndarray, n: int) -> float:
    """
    Return the share of the power of ``x`` (whole periods of ``n``) outside the bins ``ks``.

    The mean is removed first; the power is counted at the multiples of the signal's
    fundamental below Nyquist (the response of a linear loop lies at ``ks`` alone).

    Parameters
    ----------
    x : numpy.ndarray
        The samples.
    ks : numpy.ndarray
        The bins of the response.
    n : int
        The samples of one period.
    """
    periods = x.size // n
    spectrum = np.abs(np.fft.rfft(x[:periods * n] - np.mean(x[:periods * n]))) ** 2
    harmonics = spectrum[periods::periods]
    excited = np.zeros(harmonics.size, dtype=bool)
    excited[ks[ks - 1 < harmonics.size] - 1] = True
    total = float(np.sum(harmonics))
    return float(np.sum(harmonics[~excited])) / total if total > 0.0 else 0.0


@dataclasses.dataclass(frozen=True)
class Margins:
    """
    Classical margins of one loop.

    ``gain_margin_db`` (dB; inf when the phase never crosses -180 deg in the band; of several
    crossings python-control reports the one nearest 0 dB, negative where the loop tolerates
    only a gain reduction, as a conditionally stable loop does),
    ``phase_margin_deg`` (deg; inf when |L| never crosses 1), ``crossover_hz`` (Hz, the gain
    crossover; nan without one), ``delay_margin_s`` (s, PM / w_c; inf without a crossover).
    """

    gain_margin_db: float
    phase_margin_deg: float
    crossover_hz: float
    delay_margin_s: float

    def as_dict(self) -> dict:
        """Return the four fields as a dict (JSON: inf/nan become None)."""
        return {k: (v if math.isfinite(v) else None)
                for k, v in dataclasses.asdict(self).items()}


def margins_of(omega: Union[Sequence[float], np.ndarray],
               response: Union[Sequence[complex], np.ndarray]) -> Margins:
    """
    Return the margins of a frequency response with python-control.

    Parameters
    ----------
    omega : sequence of float
        Frequencies (rad/s), increasing.
    response : sequence of complex
        ``L(j w)`` at ``omega``.

    Returns
    -------
    Margins
        The margins (``control.stability_margins`` of ``control.frd``).
    """
    import control

    w = np.asarray(omega, dtype=float)
    frd = control.frd(np.asarray(response, dtype=complex), w)
    gm, pm, _, _, wgc, _ = control.stability_margins(frd)
    gm = float(gm)
    gm_db = 20.0 * math.log10(gm) if math.isfinite(gm) and gm > 0.0 else math.inf
    pm = float(pm)
    wgc = float(wgc)
    if not (math.isfinite(pm) and math.isfinite(wgc) and wgc > 0.0):
        return Margins(gm_db, math.inf, math.nan, math.inf)
    return Margins(gm_db, pm, wgc / (2.0 * math.pi), max(math.radians(pm), 0.0) / wgc)


@dataclasses.dataclass(frozen=True)
class OperatingPoint:
    """A stratum's steady state: its name, the hold time (s) and setpoint (rad/s)."""

    name: str
    time: float
    setpoint: float


def operating_points(scenario: Any, before_end: float = 0.05) -> List[OperatingPoint]:
    """
    Return one operating point per stratum: ``before_end`` s before it ends, off events.

    Parameters
    ----------
    scenario : roofbolter_plant.scenario.Scenario
        The scenario (hydraulic or reduced).
    before_end : float
        Seconds before the end of each stratum (default 0.05 s).

    Returns
    -------
    list of OperatingPoint
        In drilling order; strata shorter than ``2 before_end`` or ending after the run
        are left out.
    """
    points = []
    duration = scenario.total_steps * scenario.period
    for index, (start, end) in enumerate(scenario.stratum_times()):
        t = min(end, duration) - before_end
        while t > start + before_end and scenario.active_events(t):
            t -= before_end
        if t <= start + before_end:
            continue
        name = scenario.stratum_at(t)[1].name
        points.append(OperatingPoint('%d:%s' % (index, name), round(t / scenario.period)
                                     * scenario.period, scenario.setpoint_at(t)))
    return points


def _held_step(plant: Any, scenario: Any, k: int, current: float) -> None:
    """Integrate one control step with the exogenous inputs of step ``k`` held constant."""
    if scenario.model == 'reduced':
        p = scenario.params
        current = min(max(current, p.i_min), p.i_max)
        plant.step(current, scenario.period, start=k * scenario.period)
        return
    inputs = step_inputs(scenario, k)
    plant.step(current, scenario.period, load_torque=inputs.load_torque,
               flow_disturbance=inputs.flow_disturbance,
               torque_disturbance=inputs.torque_disturbance, load_torque_rate=0.0,
               torque_disturbance_rate=0.0, beta_scale=inputs.beta_scale)


class _Loop:
    """The closed loop of a run, stepped by hand (noise off); copied at operating points."""

    def __init__(self, run: Run) -> None:
        prep = prepare(dataclasses.replace(run, noise_std=0.0))
        self.name = run.controller
        self.scenario = prep.scenario
        self.ctrl = prep.controller
        self.delay = prep.delay
        self.plant = make_plant(self.scenario)
        self.k = 0

    def step(self, setpoint: float, d: float = 0.0,
             hold: Optional[int] = None) -> Tuple[float, float]:
        """One step: returns (current at the valve, plant input) in A; ``hold``: input step."""
        scenario, p, h = self.scenario, self.scenario.params, self.scenario.period
        current = self.ctrl.update(setpoint, self.plant.speed, h)
        if self.ctrl.divergences or not math.isfinite(current):
            raise LoopGainError('%s diverged at step %d' % (self.name, self.k))
        applied = current
        if self.delay:
            self.delay.append(current)
            applied = self.delay.popleft()
        v = min(max(applied + d, p.i_min), p.i_max)
        if hold is None:
            simulate_step(self.plant, scenario, self.k, v)
        else:
            _held_step(self.plant, scenario, hold, v)
        self.k += 1
        if not math.isfinite(self.plant.speed):
            raise LoopGainError('the plant state became non-finite at step %d' % self.k)
        return applied, v


Response = Tuple[np.ndarray, np.ndarray, float]
"""(omega (rad/s), L(j w), distortion) of one operating point."""


def loop_responses(run: Run, points: Sequence[OperatingPoint], excitation: Excitation
                   ) -> List[Union[Response, 'LoopGainError']]:
    """
    Identify ``run``'s loop gain at each of ``points`` (noise off: ``run.noise_std`` ignored).

    One run-up through the scenario; at each point the loop (controller, plant, delay line)
    is copied and the copy is excited with the exogenous inputs held.

    Parameters
    ----------
    run : Run
        Controller, scenario, plant factors, gains and input delay (steps).
    points : sequence of OperatingPoint
        Where the exogenous inputs are held, in time order.
    excitation : Excitation
        The injected signal.

    Returns
    -------
    list
        Per point ``(omega (rad/s), L(j w), distortion)``, or the :class:`LoopGainError` of a
        point where the loop failed (a failure during the run-up fails that point and all
        after it).

    Raises
    ------
    LoopGainError
        The excitation is invalid for the scenario's period.
    """
    loop = _Loop(run)
    h = loop.scenario.period
    excitation.signal(h)            # a bad excitation is the caller's error, not a point's
    out: List[Union[Response, LoopGainError]] = []
    try:
        for point in points:
            k_hold = int(round(point.time / h))
            while loop.k < k_hold:
                loop.step(loop.scenario.setpoint_at(loop.k * h))
            probe = copy.deepcopy(loop)
            try:
                out.append(identify(lambda d: probe.step(point.setpoint, d, k_hold), h,
                                    excitation))
            except (ArithmeticError, ValueError) as err:
                out.append(err if isinstance(err, LoopGainError)
                           else LoopGainError('%s at %s: %s' % (run.controller, point.name,
                                                                err)))
    except (ArithmeticError, ValueError) as err:
        failure = err if isinstance(err, LoopGainError) else LoopGainError(str(err))
        out.extend([failure] * (len(points) - len(out)))
    return out


def loop_margins(run: Run, excitation: Optional[Excitation] = None,
                 points: Optional[Sequence[OperatingPoint]] = None) -> dict:
    """
    Return the classical margins of ``run`` at each operating point and the smallest.

    Parameters
    ----------
    run : Run
        The run (controller, scenario, gains, plant factors).
    excitation : Excitation, optional
        The injected multisine (default :class:`Excitation`'s defaults).
    points : sequence of OperatingPoint, optional
        Default: :func:`operating_points` of the run's scenario.

    Returns
    -------
    dict
        ``{'points': [{'point', 'time_s', 'setpoint', gain_margin_db, phase_margin_deg,
        crossover_hz, delay_margin_s} ...], 'gain_margin_db': the one nearest 0 dB,
        'phase_margin_deg': min,
        'crossover_hz': of the point with the smallest delay margin, 'delay_margin_s': min}``
        (JSON-safe: inf/nan as None; a point where the loop failed has ``'error'``).
    """
    excitation = excitation or Excitation()
    if points is None:
        points = operating_points(prepare(run).scenario)
    rows = []
    found = []
    for point, result in zip(points, loop_responses(run, points, excitation)):
        row = {'point': point.name, 'time_s': point.time, 'setpoint': point.setpoint}
        if isinstance(result, LoopGainError):
            row['error'] = str(result)
        else:
            omega, response, ratio = result
            m = margins_of(omega, response)
            row.update(m.as_dict())
            row['distortion'] = ratio
            found.append(m)
        rows.append(row)
    out = {'points': rows, 'amplitude_a': excitation.amplitude}
    if found:
        worst = min(found, key=lambda m: m.delay_margin_s)
        out.update({'gain_margin_db': min((m.gain_margin_db for m in found), key=abs),
                    'phase_margin_deg': min(m.phase_margin_deg for m in found),
                    'crossover_hz': worst.crossover_hz,
                    'delay_margin_s': worst.delay_margin_s})
        out.update({k: (v if math.isfinite(v) else None) for k, v in out.items()
                    if isinstance(v, float)})
    return out
