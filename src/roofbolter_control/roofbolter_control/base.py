"""The common machinery of every speed controller: :class:`Controller`.

Every controller maps ``update(setpoint, measurement, dt)`` (rad/s, rad/s, s) to a valve
current (A). Shared behaviour: explicit ``dt`` (never a clock), NaN/inf inputs rejected
without touching the state, the setpoint clamp (:func:`clamp_setpoint`), output limits with
anti-windup, dead-zone compensation (Eq. 7-9), bumpless ``set_params``, ``components``
matching the ControllerState message. The parameter rules are :mod:`roofbolter_control.params`;
the families are :mod:`roofbolter_control.smc` and :mod:`roofbolter_control.adrc`.
"""

import math
from typing import Any, cast, Dict, List, Optional, Tuple

from roofbolter_control import si
from roofbolter_control.deadzone import DeadZoneCompensator
from roofbolter_control.errors import ControllerParameterError
from roofbolter_control.health import check_design
from roofbolter_control.laws import control_step
from roofbolter_control.laws import law_output
from roofbolter_control.laws import LawRecord
from roofbolter_control.laws import observer_input
from roofbolter_control.laws import state_finite
from roofbolter_control.observers import ExtendedStateObserver
from roofbolter_control.observers import ILESO
from roofbolter_control.observers import ImprovedLinearESO
from roofbolter_control.observers import ImprovedNESO
from roofbolter_control.observers import LinearESO
from roofbolter_control.observers import NonlinearESO
from roofbolter_control.observers import OK
from roofbolter_control.params import check_relations
from roofbolter_control.params import check_value
from roofbolter_control.params import COMMON_PARAMS
from roofbolter_control.params import OBSERVER_PARAMS
from roofbolter_control.transition import TrackingDifferentiator

NAN = math.nan

#: Keys of :attr:`Controller.components`, exactly the ControllerState signal fields.
COMPONENT_KEYS = ('x_d', 'x_d1', 'x_d2', 'x_d1_ddot', 'y', 'e', 'e_dot', 'e_int', 's',
                  'x2_hat', 'x3_hat', 'x4_hat', 'observer_input', 'observer_gain', 'e4_hat',
                  'f_hat', 'u0', 'u', 'current', 'saturated')

#: A measurement beyond ``MEASUREMENT_BOUND * setpoint_max`` (rad/s) is implausible and rejected
#: like NaN (with the hydraulic preset setpoint_max is the plant's speed_max).
MEASUREMENT_BOUND = 10.0


def _names_text(names):
    return ', '.join(sorted(names)) or 'the parameters'


def _finite(x):
    return x - x == 0.0


def clamp_setpoint(value: float, low: float, high: float) -> Tuple[float, bool]:
    """
    Clamp a speed setpoint to ``[low, high]`` (the one setpoint clamp of the package).

    The core clamps to ``[-setpoint_max, setpoint_max]``, the node's step logic
    (:class:`~roofbolter_control.stepper.Stepper`) to the plant's ``[0, speed_max]``.

    Parameters
    ----------
    value : float
        The setpoint (rad/s), finite.
    low, high : float
        The range (rad/s), ``low <= high``.

    Returns
    -------
    tuple of (float, bool)
        The clamped setpoint (rad/s) and whether it was clamped.
    """
    if value > high:
        return high, True
    if value < low:
        return low, True
    return value, False


def make_observer(kind: str, p: Dict[str, Any]) -> ExtendedStateObserver:
    """
    Build the observer of ``kind`` from a complete parameter dict.

    Parameters
    ----------
    kind : str
        'ineso' (Eq. 16-17), 'leso' (Eq. 14), 'neso' (Eq. 15) or 'ileso' (ref. 10).
    p : dict
        The controller's parameters (paper units plus the scales).

    Returns
    -------
    object
        An observer of :mod:`roofbolter_control.observers`.

    Raises
    ------
    ValueError
        ``kind`` is none of these.
    """
    method = p['observer_method']
    n = int(p['observer_substeps'])
    if kind == 'ineso':
        return ImprovedNESO(p['w01'], p['k1'], p['k2'], p['k3'], p['alpha1'], p['alpha2'],
                            lambda_max=p['lambda_max'], literal=p['literal_ineso'],
                            sigma=p['sigma'], speed_scale=p['speed_scale'], h=p['h'],
                            method=method, substeps=n, error_scale=p['ineso_error_scale'],
                            bandwidth_max=p['ineso_bandwidth_max'])
    if kind == 'leso':
        return LinearESO(p['beta01'], p['beta02'], p['beta03'], sigma=p['sigma'],
                         method=method, substeps=n)
    if kind == 'neso':
        return NonlinearESO(p['beta01'], p['beta02'], p['beta03'], p['neso_alpha1'],
                            p['neso_alpha2'], p['neso_alpha3'], p['neso_delta'],
                            sigma=p['sigma'], speed_scale=p['speed_scale'], method=method,
                            substeps=n)
    if kind == 'ileso':
        return ImprovedLinearESO(p['w0_ileso'], sigma=p['sigma'], method=method, substeps=n)
    raise ValueError(kind)


class Controller:
    """Common machinery of the speed controllers.

    ``update(setpoint, measurement, dt)``:

    * ``dt < 0`` (or not finite) raises ValueError; ``dt == 0`` returns the last current.
    * A NaN/inf setpoint or measurement, or a measurement beyond the plausibility bound
      :attr:`measurement_max` = ``MEASUREMENT_BOUND * setpoint_max`` (rad/s), leaves every
      state untouched, returns the last current and increments :attr:`rejected_inputs`.
    * A step that raises an arithmetic error (e.g. the literal INESO's
      ObserverDivergenceError, an overflow) or leaves a non-finite state resets the
      controller (it restarts bumplessly from the next measurement), returns the last current
      and increments :attr:`divergences` (:attr:`divergence`: the first reason). So no input
      and no valid parameter set makes ``update`` raise or puts inf/NaN in the state.
    * The setpoint is clamped to ``[-setpoint_max, setpoint_max]`` (rad/s);
      :attr:`setpoint_clamped` tells whether this step's was.
    * The transition process (Eq. 12-13) runs with step ``dt`` and gives x_d1, x_d2, x''_d1.
    * ``u`` (A) is limited to ``[u_min, u_max]``; ``saturated`` is set when clipped and the
      integrators (e_int, e4_hat, f_hat, gamma_hat) stop in the direction that deepens it
      (conditional integration with the previous step's saturation side; ``anti_windup=False``
      integrates regardless, as the paper, which has no saturation).
    * The current is the dead-zone inverse of ``u`` (Eq. 7-9) clipped to ``+-i_max``.

    ``set_params(**kw)`` validates, rebuilds what depends on gains, keeps every integral
    state, and makes the change bumpless: the jump ``u_new - u_old`` that the new gains would
    cause on the present state is absorbed into ``e4_hat`` (controllers with Eq. 43) or into a
    transfer term that decays with rate sigma (the others).
    """

    name: str = 'controller'
    observer_kind: Optional[str] = None
    own_params: Tuple[str, ...] = ()
    #: The disturbance and gain estimates (rad/s^3, (rad/s^3)/A) of the laws that adapt
    #: them; a law without them keeps these (unused) values.
    _d = 0.0
    _f = 0.0
    # instance attributes set by _build and reset (declarations only, for the type checker)
    observer: Optional[ExtendedStateObserver]
    u_unclipped: float
    _has_output: bool

    def __init__(self, params: Dict[str, Any]) -> None:
        self._params = {}
        p = self._validate(dict(params), complete=True)
        self._params = p
        self._build_checked(sorted(params))
        self.rejected_inputs = 0
        self.divergences = 0
        self.divergence = None
        self.reset()

    # ------------------------------------------------------------------ parameters
    @classmethod
    def param_names(cls) -> Tuple[str, ...]:
        """
        Return the names of the parameters this controller takes.

        Returns
        -------
        tuple of str
            :data:`~roofbolter_control.params.COMMON_PARAMS`, then the observer's, then the
            law's own (:attr:`own_params`); each is described in
            :data:`roofbolter_control.params.PARAMETERS`.
        """
        names: List[str] = list(COMMON_PARAMS)
        if cls.observer_kind:
            names += [n for n in OBSERVER_PARAMS[cls.observer_kind] if n not in names]
        names += [n for n in cls.own_params if n not in names]
        return tuple(names)

    def _validate(self, kw, complete=False):
        names = self.param_names()
        unknown = sorted(set(kw) - set(names))
        if unknown:
            raise ControllerParameterError(
                'unknown parameter %s for %s; valid: %s'
                % (', '.join(repr(u) for u in unknown), self.name, ', '.join(names)))
        p = dict(self._params)
        p.update(kw)
        if complete:
            missing = [n for n in names if n not in p]
            if missing:
                raise ControllerParameterError(
                    'missing parameter %s for %s' % (', '.join(missing), self.name))
        for n, v in kw.items():
            p[n] = check_value(n, v)
        check_relations(p, self.observer_kind)
        check_design(p, self.observer_kind)
        return p

    @property
    def params(self) -> Dict[str, Any]:
        """A copy of the parameter dictionary (paper units plus the scales, see params.py)."""
        return dict(self._params)

    def set_params(self, **kw: Any) -> None:
        """
        Change parameters at run time: validated, applied bumplessly (see class doc).

        Atomic: the change is first made on a twin (same parameters, same state): the new
        parameters, the rebuilt laws and the bumpless transfer. Only when all of it succeeds
        with every gain and state finite is it made on this controller (the same
        deterministic steps).

        Parameters
        ----------
        **kw
            Parameter name -> new value (units of :data:`roofbolter_control.params.PARAMETERS`).

        Raises
        ------
        ControllerParameterError
            A name is unknown, a value breaks its rule, or the change would make a gain or the
            state non-finite; the message names the parameters and the reason. Nothing changed.
        """
        if not kw:
            return
        p = self._validate(kw)
        twin = type(self)(self._params)
        twin._restore_state(self._save_state())
        twin._apply_params(p, kw)
        self._apply_params(p, kw)

    def _apply_params(self, p, kw):
        try:
            u_before = self.u_unclipped
            keep = self._save_state()
            old_params = self._params
            self._params = p
            self._build_checked(kw)
            self._restore_state(keep)
            self._transfer_model(old_params)
            if self._has_output:
                u_after, _ = self._output()
                delta_u0 = (u_before - u_after) * self._denominator()
                self._absorb(delta_u0)
                u_check, _ = self._output()
                self.u_unclipped = u_check
        except ControllerParameterError:
            raise
        except (ArithmeticError, ValueError, TypeError) as err:
            raise ControllerParameterError('%s rejected: %s: %s' % (
                _names_text(kw), type(err).__name__, err)) from None
        if not self._state_finite():
            raise ControllerParameterError(
                '%s rejected: the bumpless transfer would make the state non-finite'
                % _names_text(kw))

    def _build_checked(self, names):
        """:meth:`_build`, turning an arithmetic failure or a non-finite gain into a rejection."""
        try:
            self._build()
            t = sum(self._gain_values())
        except (ArithmeticError, ValueError, TypeError) as err:
            raise ControllerParameterError('%s rejected: %s: %s' % (
                _names_text(names), type(err).__name__, err)) from None
        if not t - t == 0.0:
            raise ControllerParameterError(
                '%s rejected: they give a non-finite or too large internal gain (%s)'
                % (_names_text(names), ', '.join('%.3g' % g for g in self._gain_values())))

    def _gain_values(self):
        """Return the SI gains the parameters imply (their sum must be a finite float)."""
        g = [self.td.r, self.scale_u0, self.sigma, self.S]
        if self.observer is not None:
            g += self.observer.gain_values()
        return g + self._law_gains()

    def _law_gains(self):
        return []

    def _state_finite(self):
        """
        Return True when the state carried over to the next step is finite (one cheap sum).

        The transition process, the observer states, the integrators and the unclipped u
        (which every derived term of the step, e, e', s, u0, feeds) cover all of it
        (:func:`roofbolter_control.laws.state_finite`).
        """
        o = cast(ExtendedStateObserver, self.observer)     # every law has one
        td = self.td
        return state_finite(self._law, td.x_d1, td.x_d2, self.e_int, self.u_unclipped,
                            self.bias, self._d, self._f, o.x2_hat, o.x3_hat, o.x4_hat,
                            o.x5_hat)

    # ------------------------------------------------------------------ structure
    def _build(self):
        p = self._params
        self.td = TrackingDifferentiator(si.td_acceleration(p['r'], p['speed_scale'],
                                                            p['sigma']),
                                         p['h0'], literal=p['literal_td'])
        self.dz = DeadZoneCompensator(p['delta_l_hat'], p['delta_r_hat'], p['i_max'],
                                      p['deadzone_smoothing'])
        self.observer = (make_observer(self.observer_kind, p)
                         if self.observer_kind else None)
        self.sigma = p['sigma']
        self.S = p['speed_scale']
        self.scale_u0 = si.u0_scale(p['speed_scale'], p['sigma'])
        self.u_min = p['u_min']
        self.u_max = p['u_max']
        self.setpoint_max = p['setpoint_max']
        self.measurement_max = MEASUREMENT_BOUND * p['setpoint_max']
        self.anti_windup = p['anti_windup']
        self._build_law()
        #: The constants of :func:`roofbolter_control.laws.control_step` (one record type).
        self._law = self._law_constants()

    def _build_law(self):
        pass

    def _law_constants(self) -> LawRecord:
        """Return this controller's :class:`~roofbolter_control.laws.LawRecord`."""
        raise NotImplementedError

    def _common_constants(self) -> Dict[str, Any]:
        """Return the fields of :data:`~roofbolter_control.laws.LawConstants` every law has."""
        td = self.td
        return {'anti_windup': self.anti_windup, 'setpoint_max': self.setpoint_max,
                'measurement_max': self.measurement_max, 'td_r': td.r, 'td_h0': td.h0,
                'td_literal': td.literal, 'u_min': self.u_min, 'u_max': self.u_max,
                'sigma': self.sigma, 'speed_scale': self.S, 'scale_u0': self.scale_u0}

    def _save_state(self):
        st = {k: getattr(self, k) for k in self._state_names()}
        st['td'] = (self.td.x_d1, self.td.x_d2, self.td.u1)
        if self.observer is not None:
            o = self.observer
            st['obs'] = (o.x2_hat, o.x3_hat, o.x4_hat, o.x5_hat, o.e2, o.gain)
        return st

    def _restore_state(self, st):
        st = dict(st)
        self.td.x_d1, self.td.x_d2, self.td.u1 = st.pop('td')
        if 'obs' in st:
            o = cast(ExtendedStateObserver, self.observer)
            o.x2_hat, o.x3_hat, o.x4_hat, o.x5_hat, o.e2, o.gain = st.pop('obs')
        for k, v in st.items():
            setattr(self, k, v)
        self._after_restore()

    def _after_restore(self):
        pass

    def _transfer_model(self, old_params):
        """Adjust observer states after a change of the model the observer assumes."""

    def _state_names(self):
        return ('x_d', 'x_d1', 'x_d2', 'x_d1_ddot', 'y', 'e', 'e_dot', 'e_int', 's', 'u0',
                'u', 'u_unclipped', 'current', 'saturated', 'sat_side', 'bias',
                'setpoint_clamped', '_has_output', '_start_pending')

    def reset(self, measurement: Optional[float] = None) -> None:
        """Return to the initial state.

        Parameters
        ----------
        measurement : float or None
            The speed (rad/s) the reference and the observer start at; with ``None`` they
            start at the first valid measurement passed to :meth:`update` (a bumpless start
            from a turning drill). :attr:`rejected_inputs` is kept.

        Raises
        ------
        ValueError
            ``measurement`` is not finite.
        """
        y0 = 0.0
        self._start_pending = measurement is None
        if measurement is not None:
            y0 = float(measurement)
            if not _finite(y0):
                raise ValueError('measurement must be finite, got %r' % (measurement,))
        self._start_at(y0)
        self.e_int = 0.0
        self.u0 = 0.0
        self.u = 0.0
        self.observer_input = 0.0
        self.u_unclipped = 0.0
        self.current = 0.0
        self.saturated = False
        self.sat_side = 0
        self.bias = 0.0
        self.setpoint_clamped = False
        self._has_output = False
        self._reset_law()

    def _start_at(self, y0):
        self.td.reset(y0)
        if self.observer is not None:
            self.observer.reset(y0)
        self.x_d = y0
        self.x_d1 = y0
        self.x_d2 = 0.0
        self.x_d1_ddot = 0.0
        self.y = y0
        self.e = 0.0
        self.e_dot = 0.0
        self.s = 0.0

    def _reset_law(self):
        pass

    # ------------------------------------------------------------------ stepping
    def update(self, setpoint: float, measurement: float, dt: float) -> float:
        """Run one control step and return the current to hold over the next ``dt``.

        Parameters
        ----------
        setpoint : float
            Speed setpoint x_d (rad/s); clamped to ``+-setpoint_max``.
        measurement : float
            Measured speed y (rad/s); NaN/inf or beyond :attr:`measurement_max` is rejected
            (counted in :attr:`rejected_inputs`, the last current returned).
        dt : float
            Time since the last step (s); 0 returns the last current.

        Returns
        -------
        float
            The valve current (A), within ``+-i_max``.

        Raises
        ------
        ValueError
            ``dt`` is negative or not finite.
        """
        if not dt >= 0.0 or dt == math.inf:
            raise ValueError('dt must be finite and >= 0 s, got %r' % (dt,))
        if dt == 0.0:
            return self.current
        try:
            x_d = float(setpoint)
            y = float(measurement)
        except (TypeError, ValueError, OverflowError):
            self.rejected_inputs += 1
            return self.current
        if not (x_d - x_d == 0.0 and -self.measurement_max <= y <= self.measurement_max):
            self.rejected_inputs += 1
            return self.current
        if self._start_pending:
            self._start_pending = False
            self._start_at(y)
        held = self.current
        try:
            status = self._step(x_d, y, dt)
        except ArithmeticError as err:      # ObserverDivergenceError, OverflowError, ...
            return self._diverged(held, '%s: %s' % (type(err).__name__, err))
        if status != OK:
            return self._diverged(held, 'the state is not finite after the step')
        return self.current

    def abandon(self, held: float, reason: str) -> float:
        """
        Abandon the step just run (a loss of control): reset, hold ``held``, count it.

        Parameters
        ----------
        held : float
            The current (A) to hold: the one before the abandoned step.
        reason : str
            Why (kept in :attr:`divergence` if it is the first).

        Returns
        -------
        float
            ``held`` (A).
        """
        return self._diverged(held, reason)

    def _diverged(self, held, reason):
        """Reset after a failed step, hold the last current, count it; return the current."""
        self.divergences += 1
        if self.divergence is None:
            self.divergence = reason
        self.reset()
        self.current = held
        return held

    def _step(self, x_d, y, dt):
        """One step (:func:`roofbolter_control.laws.control_step`); return its status."""
        td = self.td
        o = cast(ExtendedStateObserver, self.observer)
        bu = observer_input(self._law, self._f, self.u)     # what control_step feeds it
        (x_d, clamped, x_d1, x_d2, x_d1_ddot, z2, z3, z4, z5, e2, gain, e, e_dot, e_int, s, u0,
         u_unclipped, u, sat_side, saturated, d, f, bias, current, status) = control_step(
            self._law, o.constants, self.dz, x_d, y, dt, dt ** 3 if o.kind == ILESO else 0.0,
            td.x_d1, td.x_d2, o.x2_hat, o.x3_hat, o.x4_hat, o.x5_hat, self.e_int, self.u,
            self.sat_side, self._d, self._f, self.bias)
        if status != OK:
            if status < 4:                  # the observer's (raises, as its update does)
                raise o._error(status, e2, z2, z3, z4)
            return status
        self.setpoint_clamped = clamped
        self.x_d = x_d
        self.y = y
        td.x_d1 = self.x_d1 = x_d1
        td.x_d2 = self.x_d2 = x_d2
        td.u1 = self.x_d1_ddot = x_d1_ddot
        o.x2_hat = z2
        o.x3_hat = z3
        o.x4_hat = z4
        o.x5_hat = z5
        o.e2 = e2
        o.gain = gain
        self.e = e
        self.e_dot = e_dot
        self.e_int = e_int
        self.s = s
        self.u0 = u0
        self.u_unclipped = u_unclipped
        self.u = u
        self.observer_input = bu
        self.sat_side = sat_side
        self.saturated = saturated
        self._has_output = True
        self._d = d
        self._f = f
        self.bias = bias
        self.current = current
        return status

    def _output(self):
        """(u unclipped (A), u0 (rad/s^3)) from the present state, without stepping."""
        u, u0, s, _ = law_output(self._law, self.e, self.e_dot, self.e_int, self.x_d1_ddot,
                                 cast(ExtendedStateObserver, self.observer).x4_hat, self._d,
                                 self._f, self.bias)
        self.s = s
        return u, u0

    def _denominator(self):
        """Return the denominator D of ``u = (u0 - ...) / D`` (so du/du0 = 1/D)."""
        raise NotImplementedError

    def _absorb(self, delta_u0):
        self.bias += delta_u0

    # ------------------------------------------------------------------ reporting
    def _component_values(self):
        o = self.observer
        return {
            'x2_hat': o.x2_hat if o is not None else NAN,
            'x3_hat': o.x3_hat if o is not None else NAN,
            'x4_hat': o.x4_hat if o is not None else NAN,
            'observer_input': self.observer_input if o is not None else NAN,
            # 0 until the observer's first step after a (re)start: never NaN for a term it has
            'observer_gain': (o.gain if o.gain - o.gain == 0.0 else 0.0) if o is not None
            else NAN,
            'e4_hat': NAN,
            'f_hat': NAN,
            's': NAN,
            'e_int': NAN,
        }

    @property
    def components(self) -> Dict[str, Any]:
        """Internal signals of the last step.

        Returns
        -------
        dict
            Keys exactly :data:`COMPONENT_KEYS` (the ControllerState fields): speeds in
            rad/s, accelerations x_d2, x3_hat in rad/s^2, x_d1_ddot, x4_hat, observer_input,
            e4_hat, u0 in rad/s^3, f_hat in (rad/s^3)/A, u and current in A, saturated a
            bool; NaN for terms this controller lacks.
        """
        c = {'x_d': self.x_d, 'x_d1': self.x_d1, 'x_d2': self.x_d2,
             'x_d1_ddot': self.x_d1_ddot, 'y': self.y, 'e': self.e, 'e_dot': self.e_dot,
             'u0': self.u0, 'u': self.u, 'current': self.current,
             'saturated': bool(self.saturated)}
        c.update(self._component_values())
        return {k: c[k] for k in COMPONENT_KEYS}
