"""Health of a controller core: the loss-of-control monitor and the design's INESO limit.

No ROS: the node publishes what :class:`LossOfControlMonitor` decides on ``/diagnostics``
(:mod:`roofbolter_ros.diagnostics`) and in ControllerState; the step logic
(:class:`~roofbolter_control.stepper.Stepper`) feeds it after every update and resets the core
when it reports a loss of control.

Details: docs/modules.md, ``roofbolter_control.health``.
"""

import dataclasses
import math
from typing import Any, Mapping, Optional

from roofbolter_control.errors import ControllerParameterError
from roofbolter_control.observers import ineso_bounds

OK = 0
"""Level of a healthy controller (diagnostic_msgs/DiagnosticStatus.OK)."""
WARN = 1
"""Level of a degraded one (DiagnosticStatus.WARN): long saturation or a large error."""
ERROR = 2
"""Level after a loss of control (DiagnosticStatus.ERROR)."""

BOUND_FACTOR = 10.0
"""Margin of the observer bounds over the design's ranges (dimensionless)."""

MIN_BANDWIDTH_RATIO = 0.5
"""Smallest INESO bandwidth at its smallest gain, in units of the design's sigma (-)."""

K1_TOL = 1e-9
"""Relative tolerance of the k1 limit (dimensionless): the limit itself is accepted."""


@dataclasses.dataclass(frozen=True)
class HealthBounds:
    """What the monitor compares with (SI units).

    Attributes
    ----------
    speed : float
        Bound of ``|x2_hat|`` (rad/s).
    acceleration : float
        Bound of ``|x3_hat|`` (rad/s^2).
    disturbance : float
        Bound of ``|x4_hat|`` (rad/s^3).
    gain : float
        Bound of the observer gain factor (dimensionless; inf: only finite).
    error_band : float
        A tracking error ``|e|`` beyond it is large (rad/s).
    saturation_time : float
        Saturation that lasts this long with a growing large error is a loss of control (s).
    error_time : float
        An averaged error beyond the band for this long is a loss of control (s).
    window : float
        Time constant of the averaged saturation share and error (s).
    hold : float
        How long the level stays ERROR after a loss of control (s).
    """

    speed: float
    acceleration: float
    disturbance: float
    gain: float = math.inf
    error_band: float = 1.0
    saturation_time: float = 0.5
    error_time: float = 2.0
    window: float = 1.0
    hold: float = 1.0

    @classmethod
    def from_params(cls, p: Mapping[str, Any], gain: float = math.inf) -> 'HealthBounds':
        """
        Return the bounds of a controller with parameters ``p`` (see the module docstring).

        Parameters
        ----------
        p : mapping
            The controller's parameters (``setpoint_max`` rad/s, ``sigma`` 1/s, ``f_max``
            (rad/s^3)/A, ``u_min``, ``u_max`` A, ``speed_scale`` rad/s).
        gain : float, optional
            Bound of the observer gain factor (dimensionless), e.g. the INESO's lambda_max.

        Returns
        -------
        HealthBounds
            The bounds; ``error_band`` is the speed scale S (rad/s).
        """
        top = float(p['setpoint_max'])
        u = max(float(p['u_max']), -float(p['u_min']))
        return cls(speed=BOUND_FACTOR * top,
                   acceleration=BOUND_FACTOR * top * float(p['sigma']),
                   disturbance=BOUND_FACTOR * float(p['f_max']) * u,
                   gain=float(gain), error_band=float(p['speed_scale']))


@dataclasses.dataclass(frozen=True)
class Verdict:
    """What one monitor step decided.

    Attributes
    ----------
    level : int
        :data:`OK`, :data:`WARN` or :data:`ERROR`.
    lost : bool
        True when this step is a loss of control (the caller resets the core).
    reason : str
        Why the level is not OK ('' when it is).
    """

    level: int
    lost: bool
    reason: str


def _finite(x):
    return x - x == 0.0


class LossOfControlMonitor:
    """
    Watch one controller's steps for a loss of control (see the module docstring).

    Parameters
    ----------
    bounds : HealthBounds
        What the states and errors are compared with.

    Attributes
    ----------
    lost_control : int
        Losses of control detected (count).
    saturation_share : float
        Share of the recent steps with u clipped (0-1, averaged over ``bounds.window`` s).
    error : float
        Averaged ``|e|`` (rad/s, over ``bounds.window`` s).
    last : Verdict
        The last step's verdict.
    cause : str
        What the last loss of control or failure was: 'observer' (a state or gain not finite
        or beyond its bound), 'saturation', 'tracking' (a lasting large error), 'failure'
        (:meth:`failed`), '' (none yet).
    """

    def __init__(self, bounds: HealthBounds) -> None:
        self.bounds = bounds
        self.lost_control = 0
        self.reason = ''
        self.cause = ''
        self.reset()
        self.last = Verdict(OK, False, '')

    def reset(self) -> None:
        """Forget the running averages and the saturation episode (the counts stay)."""
        self.saturation_share = 0.0
        self.error = 0.0
        self._sat_time = 0.0          # s of saturation without a break
        self._sat_error = 0.0         # |e| when the saturation began (rad/s)
        self._err_time = 0.0          # s of the averaged |e| beyond the band without a break
        self._since_lost = math.inf   # s since the last loss of control

    def failed(self, reason: str) -> None:
        """
        Note a step the core could not complete (it reset itself): ERROR for ``hold`` s.

        Parameters
        ----------
        reason : str
            What failed.
        """
        self.reason = reason
        self.cause = 'failure'
        self.reset()
        self._since_lost = 0.0
        self.last = Verdict(ERROR, False, reason)

    def update(self, dt: float, error: float, saturated: bool, x2_hat: float = 0.0,
               x3_hat: float = 0.0, x4_hat: float = 0.0, gain: float = 1.0) -> Verdict:
        """
        Take one control step; return its :class:`Verdict`.

        Parameters
        ----------
        dt : float
            Time since the previous step (s), > 0 (a non-positive or non-finite dt counts
            as 0 for the timers).
        error : float
            Tracking error e = x_d1 - y (rad/s).
        saturated : bool
            Whether u was clipped this step.
        x2_hat, x3_hat, x4_hat : float
            Observer states (rad/s, rad/s^2, rad/s^3); 0 for a term the controller lacks.
        gain : float
            Observer gain factor (dimensionless); 1 for a controller without one.

        Returns
        -------
        Verdict
            ``lost`` True when this step is a loss of control (``lost_control`` counted).
        """
        b = self.bounds
        dt = dt if _finite(dt) and dt > 0.0 else 0.0
        a = 1.0 - math.exp(-dt / b.window)
        ae = abs(error) if _finite(error) else math.inf
        self.saturation_share += ((1.0 if saturated else 0.0) - self.saturation_share) * a
        if _finite(ae):
            self.error += (ae - self.error) * a
        self._since_lost += dt
        why = self._beyond(ae, x2_hat, x3_hat, x4_hat, gain)
        cause = 'observer'
        if why is None and saturated:
            cause = 'saturation'
            if self._sat_time == 0.0:
                self._sat_error = ae
            self._sat_time += dt
            if (self._sat_time >= b.saturation_time and ae > b.error_band
                    and ae > self._sat_error):
                why = ('u saturated for %.3g s while |e| grew from %.4g to %.4g rad/s'
                       % (self._sat_time, self._sat_error, ae))
        elif not saturated:
            self._sat_time = 0.0
        if self.error > b.error_band:
            self._err_time += dt
            if why is None and self._err_time >= b.error_time:
                why = ('the averaged |e| stayed beyond %.4g rad/s for %.3g s (%.4g rad/s)'
                       % (b.error_band, self._err_time, self.error))
                cause = 'tracking'
        else:
            self._err_time = 0.0
        if why is not None:
            self.lost_control += 1
            self.reason = why
            self.cause = cause
            self.reset()
            self._since_lost = 0.0
            self.last = Verdict(ERROR, True, why)
        elif self._since_lost < b.hold:
            self.last = Verdict(ERROR, False, 'lost control %.3g s ago: %s'
                                % (self._since_lost, self.reason))
        elif self.saturation_share > 0.5:
            self.last = Verdict(WARN, False, 'u saturated in %.0f %% of the last %.3g s'
                                % (100.0 * self.saturation_share, b.window))
        elif self.error > b.error_band:
            self.last = Verdict(WARN, False, 'tracking error %.4g rad/s beyond %.4g rad/s'
                                % (self.error, b.error_band))
        else:
            self.last = Verdict(OK, False, '')
        return self.last

    @property
    def observer_health(self) -> str:
        """'ok', or why the observer was abandoned within the last ``hold`` s."""
        if self.cause == 'observer' and self._since_lost < self.bounds.hold:
            return self.reason
        return 'ok'

    def _beyond(self, ae, x2, x3, x4, gain):
        b = self.bounds
        for name, value, bound, unit in (('|e|', ae, math.inf, 'rad/s'),
                                         ('x2_hat', x2, b.speed, 'rad/s'),
                                         ('x3_hat', x3, b.acceleration, 'rad/s^2'),
                                         ('x4_hat', x4, b.disturbance, 'rad/s^3'),
                                         ('observer gain', gain, b.gain, '')):
            if not _finite(value):
                return '%s is not finite (%r)' % (name, value)
            if abs(value) > bound:
                return '%s = %.4g %s beyond its bound %.4g %s' % (
                    name, value, unit, bound, unit)
        return None


def ineso_min_bandwidth(p: Mapping[str, Any], k1: Optional[float] = None) -> float:
    """
    Return the INESO's bandwidth at its smallest gain, ``w_base exp(k1)`` (rad/s).

    Parameters
    ----------
    p : mapping
        An INESO controller's parameters (w01, k1, k2, k3, sigma, h, observer_substeps,
        lambda_max, ineso_bandwidth_max, literal_ineso).
    k1 : float, optional
        Use this k1 instead of ``p['k1']``.

    Returns
    -------
    float
        The bandwidth (rad/s); the literal form's base is ``w01 sigma``.
    """
    k1 = float(p['k1'] if k1 is None else k1)
    if p.get('literal_ineso'):
        return float(p['w01']) * float(p['sigma']) * math.exp(k1)
    w_base, _, _ = ineso_bounds(p['w01'], k1, p['k2'], p['k3'], p['sigma'], p['h'],
                                int(p['observer_substeps']), p['observer_method'],
                                lambda_max=p['lambda_max'],
                                bandwidth_max=p['ineso_bandwidth_max'])
    return w_base * math.exp(k1)


def ineso_k1_limit(p: Mapping[str, Any], high: float = 100.0) -> float:
    """
    Return the largest k1 in ``[1, high]`` the design tolerates with the other parameters.

    The INESO bandwidth at its smallest gain (:func:`ineso_min_bandwidth`) must be at least
    ``MIN_BANDWIDTH_RATIO sigma``; found by bisection (it falls with k1 where it matters).

    Parameters
    ----------
    p : mapping
        An INESO controller's parameters (its k1 is not used).
    high : float, optional
        The upper end of k1's interval rule.

    Returns
    -------
    float
        The limit (dimensionless); ``high`` when every k1 passes, 1 when none does.
    """
    need = MIN_BANDWIDTH_RATIO * float(p['sigma'])

    def ok(k):
        try:
            return ineso_min_bandwidth(p, k) >= need
        except (ArithmeticError, ValueError):
            return False
    if ok(high):
        return float(high)
    lo, hi = 1.0, float(high)
    if not ok(lo):
        return lo
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo


def check_design(p: Mapping[str, Any], observer_kind: Optional[str] = None) -> None:
    """
    Check what the discrete-time design tolerates (the INESO's k1 limit).

    Parameters
    ----------
    p : mapping
        Every parameter of one controller.
    observer_kind : str or None
        'ineso' is checked; other kinds have no design limit here.

    Raises
    ------
    ControllerParameterError
        k1 beyond :func:`ineso_k1_limit`; the message gives the limit and why.
    """
    if observer_kind != 'ineso':
        return
    try:        # the bandwidth falls with k1: k1 itself passing is k1 <= the limit
        if ineso_min_bandwidth(p) >= MIN_BANDWIDTH_RATIO * float(p['sigma']):
            return
    except (ArithmeticError, ValueError):
        pass
    limit = ineso_k1_limit(p)
    if p['k1'] > limit * (1.0 + K1_TOL):
        raise ControllerParameterError(
            'k1 = %r is beyond the design limit k1 <= %.4g for w01 = %r, k2 = %r, k3 = %r, '
            'sigma = %.6g 1/s at h = %r s: the INESO bandwidth at its smallest gain would be '
            '%.4g rad/s, below sigma / 2 = %.4g rad/s' % (
                p['k1'], limit, p['w01'], p['k2'], p['k3'], p['sigma'], p['h'],
                ineso_min_bandwidth(p), MIN_BANDWIDTH_RATIO * p['sigma']))


def observer_gain_bound(observer: Any) -> float:
    """
    Return the bound of an observer's reported gain factor (dimensionless).

    Parameters
    ----------
    observer : object or None
        An observer of :mod:`roofbolter_control.observers`.

    Returns
    -------
    float
        The INESO's ``lambda_max`` (with a relative 1e-9 margin), else inf (finite only).
    """
    lam = getattr(observer, 'lambda_max', math.inf)
    return lam * (1.0 + 1e-9) if _finite(lam) else math.inf
