"""The nine rotary speed controllers of the paper, Section 4, selectable by name.

``make_controller(name, params=None, preset='hydraulic', plant=None)`` builds one;
``CONTROLLERS`` maps each name to its class and fixed options.

Every controller maps ``update(setpoint, measurement, dt)`` (rad/s, rad/s, s) to a valve
current (A). Gains are given in the paper's units together with the scales ``sigma`` (1/s),
``speed_scale`` S (rad/s) and ``f_nominal`` ((rad/s^3)/A) of the rule in
:mod:`roofbolter_control.presets`; with sigma = S = f_nominal = 1 every formula is the
paper's. Shared behaviour (see :class:`Controller`): explicit ``dt`` (never a clock), NaN/inf
inputs rejected without touching the state, setpoint clamp, output limits with anti-windup,
dead-zone compensation, bumpless ``set_params``, ``components`` matching the
ControllerState message.
"""

import math

from roofbolter_control.adaptation import ErrorAdaptation
from roofbolter_control.adaptation import GainAdaptation
from roofbolter_control.deadzone import DeadZoneCompensator
from roofbolter_control.observers import ImprovedLinearESO
from roofbolter_control.observers import ImprovedNESO
from roofbolter_control.observers import LinearESO
from roofbolter_control.observers import NonlinearESO
from roofbolter_control.sliding import asmc_reaching
from roofbolter_control.sliding import exponential_power_reaching
from roofbolter_control.sliding import power_reaching
from roofbolter_control.transition import TrackingDifferentiator

NAN = math.nan

#: Keys of :attr:`Controller.components`, exactly the ControllerState signal fields.
COMPONENT_KEYS = ('x_d', 'x_d1', 'x_d2', 'x_d1_ddot', 'y', 'e', 'e_dot', 'e_int', 's',
                  'x2_hat', 'x3_hat', 'x4_hat', 'observer_gain', 'e4_hat', 'f_hat', 'u0', 'u',
                  'current', 'saturated')


#: A measurement beyond ``MEASUREMENT_BOUND * setpoint_max`` (rad/s) is implausible and rejected
#: like NaN (with the hydraulic preset setpoint_max is the plant's speed_max).
MEASUREMENT_BOUND = 10.0


def _names_text(names):
    return ', '.join(sorted(names)) or 'the parameters'


class ControllerError(Exception):
    """Base class of the controller errors."""


class UnknownControllerError(ControllerError, KeyError):
    """The controller name is not in :data:`CONTROLLERS`."""

    def __str__(self):
        return self.args[0] if self.args else ''


class ControllerParameterError(ControllerError, ValueError):
    """A parameter is unknown or breaks its rule; the message names both."""


def _finite(x):
    return x - x == 0.0


_INF = math.inf
_GT0 = (0.0, _INF, True, False)
_GE0 = (0.0, _INF, False, False)
_OPEN01 = (0.0, 1.0, True, True)
_HALF01 = (0.0, 1.0, True, False)
_ANY = (-_INF, _INF, False, False)
_EXP_MAX = 700.0
"""Bound of an exponent of ``exp``: the result stays a finite float (< exp(709.78))."""
_K_MAX = 100.0
"""Bound of the INESO exponent gains k_j (Eq. 17; the paper's are 1-4): with the gain cap,
``beta0j exp(k_j)`` stays finite for any observer bandwidth the other rules admit."""

# name -> (low, high, low_open, high_open, rule text): every value must be finite and inside
# the interval; an infinite end means unbounded. The node declares the same intervals as ROS
# ranges (open ends enforced here). Cross-parameter rules are in Controller._check_relations.
_RULES = {
    'h': _GT0 + ('must be > 0 (s)',),
    'h0': _GT0 + ('must be > h',),
    'r': _GT0 + ('must be > 0',),
    'sigma': _GT0 + ('must be > 0 (1/s)',),
    'speed_scale': _GT0 + ('must be > 0 (rad/s)',),
    'f_nominal': _GT0 + ('must be > 0 ((rad/s^3)/A)',),
    'f_min': _GT0 + ('must be > 0 and <= f_nominal',),
    'f_max': _GT0 + ('must be >= f_nominal',),
    'u_min': (-_INF, 0.0, False, True, 'must be finite and < 0 (A)'),
    'u_max': (0.0, _INF, True, False, 'must be finite and > 0 (A)'),
    'i_max': _GT0 + ('must be > 0 (A)',),
    'delta_l_hat': (-_INF, 0.0, False, False, 'must be <= 0 (A)'),
    'delta_r_hat': _GE0 + ('must be >= 0 (A)',),
    'deadzone_smoothing': _GE0 + ('must be >= 0 (A)',),
    'setpoint_max': _GT0 + ('must be > 0 (rad/s)',),
    'tau1': _GT0 + ('must be > 0',),
    'tau2': _GT0 + ('must be > 0',),
    'a': _OPEN01 + ('must be in (0, 1)',),
    'b': _OPEN01 + ('must be in (0, 1)',),
    'phi': _OPEN01 + ('must be in (0, 1)',),
    'k': _GT0 + ('must be > 0',),
    'k4': _OPEN01 + ('must be in (0, 1)',),
    'k5': _GT0 + ('must be > 0',),
    'reach_exponent_max': (0.0, _EXP_MAX, True, False, 'must be in (0, 700]'),
    'w01': (1.0, _INF, True, False, 'must be > 1'),
    'k1': (1.0, _K_MAX, False, False, 'must be in [1, 100]'),
    'k2': (0.0, _K_MAX, True, False, 'must be in (0, 100]'),
    'k3': (0.0, _K_MAX, True, False, 'must be in (0, 100]'),
    'alpha1': (-_INF, 0.0, False, True, 'must be < 0 (Eq. 17: alpha1 < alpha_j - 1 <= 0)'),
    'alpha2': _GT0 + ('must be > 0 (Eq. 17: alpha2 > alpha_j - 1)',),
    'lambda_max': (1.0, _INF, True, False, 'must be > 1 (or None for the automatic bound)'),
    'ineso_error_scale': _GT0 + ('must be > 0 (units of the speed scale S)',),
    'ineso_bandwidth_max': _GT0 + ('must be > 0 rad/s (or None for the automatic bound)',),
    'beta01': _GT0 + ('must be > 0',),
    'beta02': _GT0 + ('must be > 0',),
    'beta03': _GT0 + ('must be > 0',),
    'neso_alpha1': _HALF01 + ('must be in (0, 1]',),
    'neso_alpha2': _HALF01 + ('must be in (0, 1]',),
    'neso_alpha3': _HALF01 + ('must be in (0, 1]',),
    'neso_delta': _OPEN01 + ('must be in (0, 1)',),
    'w0_ileso': _GT0 + ('must be > 0',),
    'observer_substeps': (1.0, 1000.0, False, False, 'must be an integer in [1, 1000]'),
    'tau21': _GT0 + ('must be > 0',),
    'tau22': _GT0 + ('must be > 0',),
    'a21': _OPEN01 + ('must be in (0, 1)',),
    'b21': _OPEN01 + ('must be in (0, 1)',),
    'k21': _GT0 + ('must be > 0',),
    'k31': _GT0 + ('must be > 0',),
    'k32': _GT0 + ('must be > 0',),
    'kp': _GT0 + ('must be > 0',),
    'kd': _GT0 + ('must be > 0',),
}

#: Parameters whose value is an integer.
INTEGER_PARAMS = ('observer_substeps',)

_DL = 'dimensionless, paper units'

#: One line per parameter: what it is and its unit (the node's parameter descriptions).
PARAM_DOCS = {
    'h': 'Control period h the design is for (s)',
    'h0': 'Filter factor h0 of the transition process, Eq. 13 (s)',
    'r': 'Speed factor r of the transition process, Eq. 13 (%s; SI r S sigma^2 rad/s^3)' % _DL,
    'sigma': 'Time scale sigma of the scaling rule (1/s)',
    'speed_scale': 'Speed scale S of the scaling rule (rad/s)',
    'f_nominal': 'Nominal input gain f0 ((rad/s^3)/A)',
    'f_min': 'Lower projection bound of f_hat ((rad/s^3)/A)',
    'f_max': 'Upper projection bound of f_hat ((rad/s^3)/A)',
    'u_min': 'Lower limit of the control u before dead-zone compensation (A)',
    'u_max': 'Upper limit of the control u before dead-zone compensation (A)',
    'i_max': 'Limit of the valve current after dead-zone compensation, +-i_max (A)',
    'delta_l_hat': 'Estimate of the left dead-zone boundary delta_l, Eq. 7-9 (A)',
    'delta_r_hat': 'Estimate of the right dead-zone boundary delta_r, Eq. 7-9 (A)',
    'deadzone_smoothing': 'Width of the linear blend of the dead-zone inverse at u = 0 (A)',
    'setpoint_max': 'Setpoint clamp +-setpoint_max; 10 x it bounds a plausible measurement '
                    '(rad/s)',
    'tau1': 'Reaching-law gain tau1, Eq. 32 (%s)' % _DL,
    'tau2': 'Reaching-law gain tau2, Eq. 32 (%s)' % _DL,
    'a': 'Reaching-law exponent a, Eq. 32 (dimensionless)',
    'b': 'Reaching-law exponent b, Eq. 32 (dimensionless)',
    'phi': 'Boundary layer phi of sat(s), Eq. 33 (%s)' % _DL,
    'k': 'Adaptation gain k of Eq. 43-44 (%s)' % _DL,
    'k4': 'Gain split k4 of Eq. 44-45 (dimensionless)',
    'k4_form': "Input gain the INESO assumes: 'consistent' (k4 f_hat, Eq. 45) or 'paper' "
               '(f_hat, Eq. 16 as printed)',
    'k5': 'Linear-surface gain k5, Eq. 49 (%s)' % _DL,
    'reach_exponent_max': 'Cap of |s|^a inside exp() of Eq. 32 (dimensionless)',
    'w01': 'INESO base bandwidth w01, Eq. 16 (%s; SI w01 sigma 1/s)' % _DL,
    'k1': 'INESO exponent gain k1, Eq. 17 (dimensionless)',
    'k2': 'INESO exponent gain k2, Eq. 17 (dimensionless)',
    'k3': 'INESO exponent gain k3, Eq. 17 (dimensionless)',
    'alpha1': 'INESO exponent alpha1 for |e2| < 1, Eq. 17 (dimensionless)',
    'alpha2': 'INESO exponent alpha2 for |e2| >= 1, Eq. 17 (dimensionless)',
    'lambda_max': 'Bound of the INESO gain lambda01 (dimensionless)',
    'ineso_error_scale': 'INESO error scale E: |e2| = E S is the breakpoint |e2| = 1 of Eq. 17 '
                         '(dimensionless, in units of the speed scale S)',
    'ineso_bandwidth_max': 'Bound of the INESO observer bandwidth w_base lambda01 (rad/s)',
    'beta01': 'ESO gain beta01, Eq. 14 (%s; SI beta01 sigma 1/s)' % _DL,
    'beta02': 'ESO gain beta02, Eq. 14 (%s; SI beta02 sigma^2 1/s^2)' % _DL,
    'beta03': 'ESO gain beta03, Eq. 14 (%s; SI beta03 sigma^3 1/s^3)' % _DL,
    'neso_alpha1': 'NESO fal exponent alpha1, Eq. 15 (dimensionless)',
    'neso_alpha2': 'NESO fal exponent alpha2, Eq. 15 (dimensionless)',
    'neso_alpha3': 'NESO fal exponent alpha3, Eq. 15 (dimensionless)',
    'neso_delta': 'NESO fal linear zone delta, Eq. 15 (normalised speed, dimensionless)',
    'w0_ileso': 'ILESO bandwidth w0 (%s; SI w0 sigma 1/s)' % _DL,
    'observer_substeps': 'Explicit observer sub-steps per control period (count)',
    'tau21': 'ASMC reaching gain tau21, Eq. 53 (%s)' % _DL,
    'tau22': 'ASMC reaching gain tau22, Eq. 53 (%s)' % _DL,
    'a21': 'ASMC exponent a21, Eq. 53 (dimensionless)',
    'b21': 'ASMC exponent b21, Eq. 53 (dimensionless)',
    'k21': 'ASMC adaptation gain k21, Eq. 54-55 (%s)' % _DL,
    'k31': 'ADRC proportional gain k31, Eq. 57 (%s; SI k31 sigma^2 1/s^2)' % _DL,
    'k32': 'ADRC derivative gain k32, Eq. 57 (%s; SI k32 sigma 1/s)' % _DL,
    'kp': 'PD-ILESO proportional gain kp, Eq. 59 (%s; SI kp sigma^2 1/s^2)' % _DL,
    'kd': 'PD-ILESO derivative gain kd, Eq. 59 (%s; SI kd sigma 1/s)' % _DL,
    'anti_windup': 'Conditional integration while u is clipped (true/false)',
    'literal_td': "Eq. 13 as printed, without Han's sgn(y') (true/false)",
    'literal_ineso': 'Eq. 17 unbounded, as printed (true/false)',
    'literal_reaching': 'exp(|s|^a) of Eq. 32 unbounded, as printed (true/false)',
    'observer_method': "Observer integration: 'implicit' (semi-implicit step) or 'euler'",
    'adaptation_form': "f_hat law of Eq. 44: 'normalized', 'lyapunov' or 'literal'",
}


def param_rule(name):
    """
    Return the rule of numeric parameter ``name``, or None for a bool or choice parameter.

    Returns
    -------
    tuple
        ``(low, high, low_open, high_open, text)``: the value must be finite and inside the
        interval (an infinite end is unbounded; ``*_open`` excludes the end itself); ``text``
        is the rule as the error messages state it.
    """
    return _RULES.get(name)


def _in_rule(v, rule):
    lo, hi, lo_open, hi_open = rule[:4]
    if not v - v == 0.0:
        return False
    if v < lo or (lo_open and v == lo):
        return False
    return not (v > hi or (hi_open and v == hi))


_BOOL_PARAMS = ('literal_td', 'literal_ineso', 'literal_reaching', 'anti_windup')
_CHOICE_PARAMS = {'observer_method': ('implicit', 'euler'),
                  'k4_form': ('consistent', 'paper'),
                  'adaptation_form': ('normalized', 'lyapunov', 'literal')}

#: Parameters every controller takes.
COMMON_PARAMS = ('h', 'h0', 'r', 'sigma', 'speed_scale', 'f_nominal', 'f_min', 'f_max',
                 'u_min', 'u_max', 'i_max', 'delta_l_hat', 'delta_r_hat',
                 'deadzone_smoothing', 'setpoint_max', 'anti_windup', 'literal_td',
                 'observer_method', 'observer_substeps')

_OBSERVER_PARAMS = {
    'ineso': ('w01', 'k1', 'k2', 'k3', 'alpha1', 'alpha2', 'lambda_max', 'literal_ineso',
              'ineso_error_scale', 'ineso_bandwidth_max'),
    'leso': ('beta01', 'beta02', 'beta03'),
    'neso': ('beta01', 'beta02', 'beta03', 'neso_alpha1', 'neso_alpha2', 'neso_alpha3',
             'neso_delta'),
    'ileso': ('w0_ileso',),
}


def _make_observer(kind, p):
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

    name = 'controller'
    observer_kind = None
    own_params = ()

    def __init__(self, params):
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
    def param_names(cls):
        names = list(COMMON_PARAMS)
        if cls.observer_kind:
            names += [n for n in _OBSERVER_PARAMS[cls.observer_kind] if n not in names]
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
            if n in _BOOL_PARAMS:
                if not isinstance(v, bool):
                    raise ControllerParameterError('%s must be true or false, got %r' % (n, v))
                continue
            if n in _CHOICE_PARAMS:
                if v not in _CHOICE_PARAMS[n]:
                    raise ControllerParameterError(
                        '%s must be one of %s, got %r' % (n, ', '.join(_CHOICE_PARAMS[n]), v))
                continue
            if n in ('lambda_max', 'ineso_bandwidth_max') and v is None:
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ControllerParameterError('%s must be a number, got %r' % (n, v))
            try:
                v = float(v)
            except OverflowError:
                raise ControllerParameterError('%s must be finite, got %r' % (n, v)) from None
            rule = _RULES[n]
            if not _in_rule(v, rule) or (n in INTEGER_PARAMS and v != int(v)):
                raise ControllerParameterError('%s %s, got %r' % (n, rule[4], v))
            p[n] = int(v) if n in INTEGER_PARAMS else v
        self._check_relations(p)
        return p

    def _check_relations(self, p):
        def need(ok, msg):
            if not ok:
                raise ControllerParameterError(msg)
        need(p['h0'] > p['h'], 'h0 must be > h (Eq. 13), got h0 = %r, h = %r'
             % (p['h0'], p['h']))
        need(p['f_min'] <= p['f_nominal'] <= p['f_max'],
             'f_min <= f_nominal <= f_max required, got %r, %r, %r'
             % (p['f_min'], p['f_nominal'], p['f_max']))
        need(p['u_min'] < 0.0 < p['u_max'], 'u_min < 0 < u_max required, got %r, %r'
             % (p['u_min'], p['u_max']))
        if self.observer_kind == 'neso':
            need(p['neso_alpha3'] < p['neso_alpha2'] < p['neso_alpha1'],
                 'neso_alpha3 < neso_alpha2 < neso_alpha1 required (Eq. 15), got %r, %r, %r'
                 % (p['neso_alpha3'], p['neso_alpha2'], p['neso_alpha1']))

    @property
    def params(self):
        """A copy of the parameter dictionary (paper units plus the scales)."""
        return dict(self._params)

    def set_params(self, **kw):
        """
        Change parameters at run time: validated, applied bumplessly (see class doc).

        Atomic: the change is first made on a twin (same parameters, same state): the new
        parameters, the rebuilt laws and the bumpless transfer. Only when all of it succeeds
        with every gain and state finite is it made on this controller (the same
        deterministic steps). On any failure nothing changes and
        :class:`ControllerParameterError`, naming the parameters and the reason, is the only
        exception raised.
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
        (which every derived term of the step, e, e', s, u0, feeds) cover all of it.
        """
        o = self.observer
        td = self.td
        t = td.x_d1 + td.x_d2 + self.e_int + self.u_unclipped + self.bias + self._law_sum()
        if o is not None:
            t += o.x2_hat + o.x3_hat + o.x4_hat + o.x5_hat
        return t - t == 0.0

    def _law_sum(self):
        return 0.0

    # ------------------------------------------------------------------ structure
    def _build(self):
        p = self._params
        self.td = TrackingDifferentiator(p['r'] * p['speed_scale'] * p['sigma'] ** 2, p['h0'],
                                         literal=p['literal_td'])
        self.dz = DeadZoneCompensator(p['delta_l_hat'], p['delta_r_hat'], p['i_max'],
                                      p['deadzone_smoothing'])
        self.observer = (_make_observer(self.observer_kind, p)
                         if self.observer_kind else None)
        self.sigma = p['sigma']
        self.S = p['speed_scale']
        self.scale_u0 = p['speed_scale'] * p['sigma'] ** 2
        self.u_min = p['u_min']
        self.u_max = p['u_max']
        self.setpoint_max = p['setpoint_max']
        self.measurement_max = MEASUREMENT_BOUND * p['setpoint_max']
        self.anti_windup = p['anti_windup']
        self._build_law()

    def _build_law(self):
        pass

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
            o = self.observer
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

    def reset(self, measurement=None):
        """Return to the initial state.

        The reference and the observer start at ``measurement`` (rad/s); with ``None`` they
        start at the first valid measurement passed to :meth:`update` (a bumpless start from
        a turning drill). :attr:`rejected_inputs` is kept.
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
    def update(self, setpoint, measurement, dt):
        """Run one control step and return the current (A) to hold over the next ``dt``.

        ``setpoint`` and ``measurement`` in rad/s, ``dt`` in s.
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
        sm = self.setpoint_max
        if x_d > sm:
            x_d = sm
            self.setpoint_clamped = True
        elif x_d < -sm:
            x_d = -sm
            self.setpoint_clamped = True
        else:
            self.setpoint_clamped = False
        held = self.current
        try:
            current = self._step(x_d, y, dt)
        except ArithmeticError as err:      # ObserverDivergenceError, OverflowError, ...
            return self._diverged(held, '%s: %s' % (type(err).__name__, err))
        if not self._state_finite():
            return self._diverged(held, 'the state is not finite after the step')
        return current

    def _diverged(self, held, reason):
        """Reset after a failed step, hold the last current, count it; return the current."""
        self.divergences += 1
        if self.divergence is None:
            self.divergence = reason
        self.reset()
        self.current = held
        return held

    def _step(self, x_d, y, dt):
        self.x_d = x_d
        self.y = y
        self.x_d1, self.x_d2, self.x_d1_ddot = self.td.update(x_d, dt)
        self._step_states(y, dt)
        u, u0 = self._output()
        self.u0 = u0
        self.u_unclipped = u
        if u > self.u_max:
            u = self.u_max
            self.sat_side = 1
        elif u < self.u_min:
            u = self.u_min
            self.sat_side = -1
        else:
            self.sat_side = 0
        self.saturated = self.sat_side != 0
        if not self.anti_windup:
            self.sat_side = 0
        self.u = u
        self._has_output = True
        self._adapt(u, dt)
        if self.bias != 0.0:
            self.bias *= math.exp(-self.sigma * dt)
        self.current = self.dz.current(u)
        return self.current

    def _step_states(self, y, dt):
        raise NotImplementedError

    def _output(self):
        """(u unclipped (A), u0 (rad/s^3)) from the present state, without stepping."""
        raise NotImplementedError

    def _adapt(self, u, dt):
        pass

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
            'observer_gain': o.gain if o is not None else NAN,
            'e4_hat': NAN,
            'f_hat': NAN,
            's': NAN,
            'e_int': NAN,
        }

    @property
    def components(self):
        """Internal signals of the last step.

        Keys exactly :data:`COMPONENT_KEYS`; NaN for terms this controller lacks.
        """
        c = {'x_d': self.x_d, 'x_d1': self.x_d1, 'x_d2': self.x_d2,
             'x_d1_ddot': self.x_d1_ddot, 'y': self.y, 'e': self.e, 'e_dot': self.e_dot,
             'u0': self.u0, 'u': self.u, 'current': self.current,
             'saturated': bool(self.saturated)}
        c.update(self._component_values())
        return {k: c[k] for k in COMPONENT_KEYS}


class SlidingModeINESO(Controller):
    """SMC-INESO (Eq. 12-45) and its five ablations of Section 4.1.

    Paper equations (sigma = S = f_nominal = 1)::

        e = x_d1 - x2_hat,  e' = x_d2 - x3_hat
        s = e + int(e) + e'                                               (29)
        u0 = tau1 exp(|s|^a) sat(s) + tau2 s^b + e' + e + x''_d1 + e4_hat (42)
        e4_hat' = k s                                                     (43)
        f_hat' = -k (1 - k4) u s   (printed: +k (1 - k4) u s)             (44)
        u = (u0 - x4_hat) / (k4 f_hat)                                    (45)

    Preset (paper): tau1 = tau2 = 0.5, a = 0.5, b = 1/3, k = 1, k4 = 0.8, INESO w01 = 6,
    k1..3 = 1, 2, 3 (Section 4 prints k3 = 4, see ImprovedNESO), alpha1 = -0.75,
    alpha2 = 0.5; phi is not given (0 < phi < 1): 0.5.

    Variants (fixed by the registry name): ``surface`` 'integral' (29) or 'linear' (49:
    ``s = k5 e + e'``, ``u0 = R(s) + k5 e' + x''_d1 + e4_hat`` (50)); ``reaching``
    'exponential_power' (32-33) or 'power' (51: ``R = tau1 |s|^a sgn(s)``); ``observer``
    'ineso', 'leso', 'neso'; ``adaptation`` False for SMC-INESO/AL (e4_hat = 0, f_hat =
    f_nominal).

    SI form (rule of :mod:`presets`): ``s = e + sigma int(e) + e'/sigma``, ``u0 = x''_d1 +
    sigma e' + sigma^2 e + S sigma^2 R(s/S) + e4_hat``, ``e4_hat' = k sigma^3 s``,
    ``f_hat' = -k (1 - k4) f_nom^2 / (S^2 sigma) u s / (1 + u_n^2)``, ``u_n = f_nom u /
    (S sigma^2)``.

    Deviations (default -> literal option): Eq. 44 sign and normalisation
    (``adaptation_form`` 'normalized' -> 'lyapunov' (sign only) or 'literal'), INESO lambda
    bound (``literal_ineso``), k3 = 3 (``k3=4``), exp(|s|^a) bounded (``literal_reaching``),
    Han's TD sign (``literal_td``), semi-implicit observer step (``observer_method='euler'``),
    anti-windup; see DEVIATIONS.md for the measurements.
    """

    name = 'smc_ineso'
    observer_kind = 'ineso'
    surface = 'integral'
    reaching = 'exponential_power'
    adaptation = True
    own_params = ('tau1', 'tau2', 'a', 'b', 'phi', 'k', 'k4', 'k4_form', 'reach_exponent_max',
                  'literal_reaching', 'adaptation_form')

    def _build_law(self):
        p = self._params
        self.tau1 = p['tau1']
        self.tau2 = p['tau2']
        self.a = p['a']
        self.b_pow = p['b']
        self.phi = p['phi']
        self.k4 = p['k4']
        # input gain the observer assumes: k4 f_hat (consistent with Eq. 45) or f_hat (Eq. 16)
        self.obs_gain = p['k4'] if p['k4_form'] == 'consistent' else 1.0
        self.k5 = p.get('k5', 1.0)
        self.exp_max = None if p['literal_reaching'] else p['reach_exponent_max']
        sig = self.sigma
        S = self.S
        fn = p['f_nominal']
        self.e4_adapt = ErrorAdaptation(p['k'] * sig ** 3)
        form = p['adaptation_form']
        self.f_adapt = GainAdaptation(p['k'] * (1.0 - p['k4']) * fn * fn / (S * S * sig),
                                      p['f_min'], p['f_max'], fn,
                                      literal=form == 'literal',
                                      normalization=(fn / (S * sig * sig)
                                                     if form == 'normalized' else 0.0))

    def _state_names(self):
        return Controller._state_names(self) + ('_e4', '_f')

    def _after_restore(self):
        self.e4_adapt.e4_hat = self._e4
        self.f_adapt.f_hat = self._f

    def _law_sum(self):
        return self._e4 + self._f

    def _law_gains(self):
        fa = self.f_adapt
        return [self.e4_adapt.gain, fa.gain, fa.normalization, fa.f0]

    def _transfer_model(self, old_params):
        # the observer's input gain k4 f_hat (consistent form) changed: keep its predicted
        # acceleration rate obs_gain f_hat u + x4_hat, so the next step sees no jump
        old_gain = old_params['k4'] if old_params['k4_form'] == 'consistent' else 1.0
        if old_gain != self.obs_gain:
            self.observer.x4_hat += (old_gain - self.obs_gain) * self._f * self.u

    def _reset_law(self):
        self.e4_adapt.reset()
        self.f_adapt.reset()
        self._e4 = 0.0
        self._f = self.f_adapt.f_hat

    def _step_states(self, y, dt):
        self.observer.update(y, self.obs_gain * self._f * self.u, dt)
        o = self.observer
        e = self.x_d1 - o.x2_hat
        self.e = e
        self.e_dot = self.x_d2 - o.x3_hat
        if self.surface == 'integral' and not self.sat_side * e > 0.0:
            self.e_int += dt * e

    def _output(self):
        sig = self.sigma
        e = self.e
        ed = self.e_dot
        if self.surface == 'integral':
            s = e + sig * self.e_int + ed / sig
            lin = sig * ed + sig * sig * e
        else:
            s = self.k5 * e + ed / sig
            lin = self.k5 * sig * ed
        self.s = s
        S = self.S
        if self.reaching == 'exponential_power':
            r = exponential_power_reaching(s / S, self.tau1, self.tau2, self.a, self.b_pow,
                                           self.phi, self.exp_max)
        else:
            r = power_reaching(s / S, self.tau1, self.a)
        u0 = self.x_d1_ddot + lin + self.scale_u0 * r + self._e4 + self.bias
        u = (u0 - self.observer.x4_hat) / (self.k4 * self._f)
        return u, u0

    def _denominator(self):
        return self.k4 * self._f

    def _absorb(self, delta_u0):
        if self.adaptation:
            self._e4 += delta_u0
            self.e4_adapt.e4_hat = self._e4
        else:
            self.bias += delta_u0

    def _adapt(self, u, dt):
        if not self.adaptation:
            return
        side = self.sat_side
        self._e4 = self.e4_adapt.update(self.s, dt, side)
        self._f = self.f_adapt.update(u, self.s, dt, side * (1 if u * side > 0 else 0))

    def _component_values(self):
        c = Controller._component_values(self)
        c['s'] = self.s
        c['e_int'] = self.e_int if self.surface == 'integral' else NAN
        c['e4_hat'] = self._e4
        c['f_hat'] = self._f
        return c


class SlidingModeINESOLinearSurface(SlidingModeINESO):
    """SMC-INESO-LSS: linear surface Eq. 49 and law Eq. 50, k5 = 1 (paper)."""

    name = 'smc_ineso_lss'
    surface = 'linear'
    own_params = SlidingModeINESO.own_params + ('k5',)


class SlidingModeINESOPowerReaching(SlidingModeINESO):
    """SMC-INESO-PRL: power reaching law, Eq. 51 (``tau1 |s|^a sgn(s)``)."""

    name = 'smc_ineso_prl'
    reaching = 'power'


class SlidingModeLESO(SlidingModeINESO):
    """SMC-INESO-LESO: linear ESO with beta = [100, 600, 1000] (paper)."""

    name = 'smc_ineso_leso'
    observer_kind = 'leso'


class SlidingModeNESO(SlidingModeINESO):
    """SMC-INESO-NESO: fal ESO, beta = [100, 600, 1000], alpha = [1, 0.75, 0.5] (paper)."""

    name = 'smc_ineso_neso'
    observer_kind = 'neso'


class SlidingModeINESONoAdaptation(SlidingModeINESO):
    """SMC-INESO/AL: no adaptation laws (e4_hat = 0, f_hat = f_nominal)."""

    name = 'smc_ineso_no_al'
    adaptation = False

    def _component_values(self):
        c = SlidingModeINESO._component_values(self)
        c['e4_hat'] = NAN
        return c


class AdaptiveSMC(Controller):
    """ASMC (ref. 5), Eq. 52-55, with the gaps settled as follows.

    ::

        u = (u0 - gamma_hat) / f_hat                                             (52)
        u0 = x''_d1 + tau21 |s|^(a21 sgn(|s|-1)) sat(s) + tau22 |s|^(b21 sgn(|s|-1)) s   (53)
        gamma_hat' = -k21 s                                                      (54)
        f_hat' = -k21 u s,  projected onto [f_min, f_max]                         (55)

    Paper: tau21 = tau22 = 0.5, a21 = 0.6, b21 = 0.8, k21 = 1.

    Gaps settled (documented in DEVIATIONS.md):

    * ``s`` is not defined for ASMC: the integral surface Eq. 29 is used (as SMC-INESO), with
      ``e = x_d1 - x2_hat``, ``e' = x_d2 - x3_hat`` from a linear ESO (paper LESO gains) used
      only as a differentiator; its x4_hat is not used in the law (reported NaN).
    * Eq. 54 prints ``gamma_hat = -k21 s`` (algebraic). Read as an adaptation law
      ``gamma_hat' = -k21 s``: with ``x3' = f u + gamma`` and V = s^2/2 + (gamma_hat -
      gamma)^2/(2 k21) the cross term cancels for this sign (s > 0 needs more u, so
      gamma_hat falls). SI: ``-k21 sigma^3 s``.
    * Eq. 55's sign is the Lyapunov one (the same derivation as Eq. 44's default); its
      lower bound is f_min from the plant (f_hat > 0 keeps Eq. 52 finite). SI gain
      ``k21 f_nom^2 / (S^2 sigma)``.
    * ``phi`` of sat() is the SMC-INESO one (0.5).
    """

    name = 'asmc'
    observer_kind = 'leso'
    own_params = ('tau21', 'tau22', 'a21', 'b21', 'k21', 'phi', 'adaptation_form')

    def _build_law(self):
        p = self._params
        sig = self.sigma
        S = self.S
        fn = p['f_nominal']
        self.g_adapt = ErrorAdaptation(-p['k21'] * sig ** 3)
        form = p['adaptation_form']
        self.f_adapt = GainAdaptation(p['k21'] * fn * fn / (S * S * sig), p['f_min'],
                                      p['f_max'], fn,
                                      normalization=(fn / (S * sig * sig)
                                                     if form == 'normalized' else 0.0))
        self.law = (p['tau21'], p['tau22'], p['a21'], p['b21'], p['phi'])

    def _state_names(self):
        return Controller._state_names(self) + ('_g', '_f')

    def _after_restore(self):
        self.g_adapt.e4_hat = self._g
        self.f_adapt.f_hat = self._f

    def _law_sum(self):
        return self._g + self._f

    def _law_gains(self):
        fa = self.f_adapt
        return [self.g_adapt.gain, fa.gain, fa.normalization, fa.f0]

    def _reset_law(self):
        self.g_adapt.reset()
        self.f_adapt.reset()
        self._g = 0.0
        self._f = self.f_adapt.f_hat

    def _step_states(self, y, dt):
        self.observer.update(y, self._f * self.u, dt)
        o = self.observer
        e = self.x_d1 - o.x2_hat
        self.e = e
        self.e_dot = self.x_d2 - o.x3_hat
        if not self.sat_side * e > 0.0:
            self.e_int += dt * e

    def _output(self):
        sig = self.sigma
        s = self.e + sig * self.e_int + self.e_dot / sig
        self.s = s
        t21, t22, a21, b21, phi = self.law
        u0 = (self.x_d1_ddot + self.scale_u0 * asmc_reaching(s / self.S, t21, t22, a21, b21,
                                                             phi) + self.bias)
        return (u0 - self._g) / self._f, u0

    def _denominator(self):
        return self._f

    def _absorb(self, delta_u0):
        self._g -= delta_u0
        self.g_adapt.e4_hat = self._g

    def _adapt(self, u, dt):
        side = self.sat_side
        # gamma_hat enters with a minus sign: it deepens saturation when it moves against u
        self._g = self.g_adapt.update(self.s, dt, -side)
        self._f = self.f_adapt.update(u, self.s, dt, side * (1 if u * side > 0 else 0))

    def _component_values(self):
        c = Controller._component_values(self)
        c['x4_hat'] = NAN
        c['s'] = self.s
        c['e_int'] = self.e_int
        c['e4_hat'] = NAN
        c['f_hat'] = self._f
        return c


class ActiveDisturbanceRejection(Controller):
    """ADRC (ref. 9), Eq. 56-57, with a linear ESO (paper: beta = [100, 600, 1000]).

    ``u = (u0 - x4_hat) / f0``, ``u0 = k31 (x_d1 - x2_hat) + k32 (x_d2 - x3_hat)``;
    paper k31 = 6, k32 = 8. f0 = f_nominal (the paper's nominal gain, not given
    numerically). SI: ``u0 = k31 sigma^2 e + k32 sigma e'``. Eq. 57 as printed has no
    x''_d1 feed-forward; kept.
    """

    name = 'adrc'
    observer_kind = 'leso'
    own_params = ('k31', 'k32')

    def _build_law(self):
        p = self._params
        sig = self.sigma
        self.kp_si = p['k31'] * sig * sig
        self.kd_si = p['k32'] * sig
        self.f0 = p['f_nominal']

    def _law_gains(self):
        return [self.kp_si, self.kd_si, self.f0]

    def _step_states(self, y, dt):
        self.observer.update(y, self.f0 * self.u, dt)
        o = self.observer
        self.e = self.x_d1 - o.x2_hat
        self.e_dot = self.x_d2 - o.x3_hat

    def _output(self):
        u0 = self.kp_si * self.e + self.kd_si * self.e_dot + self.bias
        return (u0 - self.observer.x4_hat) / self.f0, u0

    def _denominator(self):
        return self.f0


class PDImprovedLESO(ActiveDisturbanceRejection):
    """PD-ILESO (ref. 10), Eq. 58-59: ``u = (u0 - x4_hat) / f0``, ``u0 = kp e + kd e'``.

    Paper: ``kp = 10, k_i = 112`` for a PD law. Settled: a PD law has no k_i, so the second
    printed gain must be k_d; ``kd = 112`` puts a closed-loop pole at ``-112 sigma`` (15 000
    rad/s on the hydraulic plant, 30 times past the discrete limit 2/h) and saturates the
    valve 100 % of the time (measured, DEVIATIONS.md). Preset: ``kd = 2 sqrt(kp) = 6.32``
    (critically damped ``s^2 + kd s + kp``); ``kd=112`` remains selectable.
    SI: ``u0 = kp sigma^2 e + kd sigma e'``. Observer: :class:`ImprovedLinearESO`.
    """

    name = 'pd_ileso'
    observer_kind = 'ileso'
    own_params = ('kp', 'kd')

    def _build_law(self):
        p = self._params
        sig = self.sigma
        self.kp_si = p['kp'] * sig * sig
        self.kd_si = p['kd'] * sig
        self.f0 = p['f_nominal']


#: Registry: controller name -> class.
CONTROLLERS = {
    'smc_ineso': SlidingModeINESO,
    'smc_ineso_lss': SlidingModeINESOLinearSurface,
    'smc_ineso_prl': SlidingModeINESOPowerReaching,
    'smc_ineso_leso': SlidingModeLESO,
    'smc_ineso_neso': SlidingModeNESO,
    'smc_ineso_no_al': SlidingModeINESONoAdaptation,
    'asmc': AdaptiveSMC,
    'adrc': ActiveDisturbanceRejection,
    'pd_ileso': PDImprovedLESO,
}


def controller_class(name):
    """Return the class registered under ``name`` (:class:`UnknownControllerError` if none)."""
    try:
        return CONTROLLERS[name]
    except (KeyError, TypeError):
        raise UnknownControllerError(
            'unknown controller %r; valid names: %s' % (name, ', '.join(CONTROLLERS)))


def make_controller(name, params=None, preset='hydraulic', plant=None):
    """Build controller ``name`` from ``preset`` ('paper' or 'hydraulic').

    ``params`` override the preset. ``plant`` (dict or HydraulicParams) feeds the hydraulic
    scaling rule; with ``None`` the default plant configuration of roofbolter_plant is used.
    """
    from roofbolter_control.presets import preset_params

    cls = controller_class(name)
    base = preset_params(name, preset, plant)
    if params:
        unknown = sorted(set(params) - set(cls.param_names()))
        if unknown:
            raise ControllerParameterError(
                'unknown parameter %s for %s; valid: %s'
                % (', '.join(repr(u) for u in unknown), name, ', '.join(cls.param_names())))
        base.update(params)
    return cls(base)
