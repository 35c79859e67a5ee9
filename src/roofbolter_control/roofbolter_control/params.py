"""The one table of the controller parameters: meaning, unit, paper equation, rule.

Every parameter any controller takes has one :class:`Param` entry in :data:`PARAMETERS`. The
validation (:func:`check_value`, :func:`check_relations`), the ROS node's parameter
descriptions and ranges (:mod:`roofbolter_control.params_ros`) and the reference
``PARAMETERS.md`` (:mod:`roofbolter_control.params_doc`) are all read from it.

Details: docs/modules.md, ``roofbolter_control.params``.
"""

import dataclasses
import math
from typing import Any, Dict, Mapping, Optional, Tuple

from roofbolter_control.errors import ControllerParameterError

_INF = math.inf

EXP_MAX = 700.0
"""Bound of an exponent of ``exp``: the result stays a finite float (< exp(709.78))."""
K_MAX = 100.0
"""Bound of the INESO exponent gains k_j (Eq. 17; the paper's are 1-4): with the gain cap,
``beta0j exp(k_j)`` stays finite for any observer bandwidth the other rules admit."""

PAPER_UNITS = 'dimensionless (paper units)'
"""Unit of a gain given in the paper's nondimensional units; its entry states the SI form."""


@dataclasses.dataclass(frozen=True)
class Param:
    """One controller parameter.

    Attributes
    ----------
    name : str
        The parameter name (also the ROS parameter name).
    kind : str
        'float', 'int', 'bool' (an option, true/false) or 'choice' (an option, one of
        ``choices``).
    meaning : str
        What it is, one sentence.
    unit : str
        SI unit, 'dimensionless', :data:`PAPER_UNITS` (then ``si`` gives the SI form),
        'count', or '-' for an option.
    equation : str
        Where the paper defines it ('Eq. 32', 'Section 4') or 'not in the paper (...)'.
    low, high : float
        The interval of a numeric parameter (``-inf``/``inf``: unbounded).
    low_open, high_open : bool
        Whether the end itself is excluded.
    rule : str
        The rule as the error messages state it (e.g. 'must be in (0, 1)').
    choices : tuple of str
        The values of a 'choice' option.
    automatic : bool
        ``None`` is allowed and means the automatic bound.
    si : str
        The SI form of a gain in paper units ('' if the value is SI already).
    """

    name: str
    kind: str
    meaning: str
    unit: str
    equation: str
    low: float = -_INF
    high: float = _INF
    low_open: bool = False
    high_open: bool = False
    rule: str = ''
    choices: Tuple[str, ...] = ()
    automatic: bool = False
    si: str = ''

    @property
    def numeric(self) -> bool:
        """True for a 'float' or 'int' parameter (it has an interval rule)."""
        return self.kind in ('float', 'int')

    @property
    def interval(self) -> Tuple[float, float, bool, bool]:
        """``(low, high, low_open, high_open)``."""
        return (self.low, self.high, self.low_open, self.high_open)


def _num(name, meaning, unit, equation, interval, rule, si='', kind='float', automatic=False):
    lo, hi, lo_open, hi_open = interval
    return Param(name, kind, meaning, unit, equation, lo, hi, lo_open, hi_open, rule,
                 automatic=automatic, si=si)


def _opt(name, meaning, equation, choices=()):
    if choices:
        return Param(name, 'choice', meaning, '-', equation,
                     rule='must be one of %s' % ', '.join(choices), choices=tuple(choices))
    return Param(name, 'bool', meaning, '-', equation, rule='must be true or false')


_GT0 = (0.0, _INF, True, False)
_GE0 = (0.0, _INF, False, False)
_OPEN01 = (0.0, 1.0, True, True)
_HALF01 = (0.0, 1.0, True, False)
_RULE = 'not in the paper (the scaling rule of presets.py)'
_IMPL = 'not in the paper (implementation)'
_PLANT = 'not printed (from the design plant)'

_TABLE = (
    # --- common: sampling, scaling rule, limits, dead zone ---------------------------------
    _num('h', 'Control period h the design is for', 's', 'Section 4 (h = 0.002 s)', _GT0,
         'must be > 0 (s)'),
    _num('h0', 'Filter factor h0 of the transition process (tracking differentiator)', 's',
         'Eq. 13', _GT0, 'must be > h'),
    _num('r', 'Speed factor r of the transition process (acceleration bound)', PAPER_UNITS,
         'Eq. 13', _GT0, 'must be > 0', si='r S sigma^2 (rad/s^3)'),
    _num('sigma', 'Time scale sigma of the scaling rule (the design runs sigma times faster '
         "than the paper's unit-time design)", '1/s', _RULE, _GT0, 'must be > 0 (1/s)'),
    _num('speed_scale', "Speed scale S of the scaling rule (the paper's speed unit)", 'rad/s',
         _RULE, _GT0, 'must be > 0 (rad/s)'),
    _num('f_nominal', 'Nominal input gain f0 of the reduced model', '(rad/s^3)/A',
         'Eq. 11, 45, 57', _GT0, 'must be > 0 ((rad/s^3)/A)'),
    _num('f_min', 'Lower projection bound of the input-gain estimate f_hat', '(rad/s^3)/A',
         'Eq. 44, 55; the bound is %s' % _PLANT, _GT0,
         'must be > 0 and <= f_nominal'),
    _num('f_max', 'Upper projection bound of the input-gain estimate f_hat', '(rad/s^3)/A',
         'Eq. 44, 55; the bound is %s' % _PLANT, _GT0,
         'must be >= f_nominal'),
    _num('u_min', 'Lower limit of the control u before dead-zone compensation', 'A',
         'Eq. 45; the limit is %s' % _PLANT, (-_INF, 0.0, False, True),
         'must be finite and < 0 (A)'),
    _num('u_max', 'Upper limit of the control u before dead-zone compensation', 'A',
         'Eq. 45; the limit is %s' % _PLANT, (0.0, _INF, True, False),
         'must be finite and > 0 (A)'),
    _num('i_max', 'Limit +-i_max of the valve current after dead-zone compensation', 'A',
         'Eq. 7-9; the limit is %s' % _PLANT, _GT0, 'must be > 0 (A)'),
    _num('delta_l_hat', 'Estimate of the left dead-zone boundary delta_l', 'A', 'Eq. 6-9',
         (-_INF, 0.0, False, False), 'must be <= 0 (A)'),
    _num('delta_r_hat', 'Estimate of the right dead-zone boundary delta_r', 'A', 'Eq. 6-9',
         _GE0, 'must be >= 0 (A)'),
    _num('deadzone_smoothing', 'Width of the linear blend of the dead-zone inverse at u = 0 '
         "(0 = the paper's discontinuous inverse)", 'A', 'Eq. 7-9; the blend is %s' % _IMPL, _GE0,
         'must be >= 0 (A)'),
    _num('setpoint_max', 'Setpoint clamp +-setpoint_max; 10 x it bounds a plausible '
         'measurement', 'rad/s', _IMPL, _GT0, 'must be > 0 (rad/s)'),
    _opt('anti_windup', 'Conditional integration of e_int, e4_hat, f_hat, gamma_hat while u is '
         'clipped (false: integrate regardless, as the paper, which has no saturation)',
         _IMPL),
    _opt('literal_td', "Transition process as printed, without Han's sgn(y') (true) or with it "
         '(false)', 'Eq. 13'),
    _opt('observer_method', "Observer integration: 'implicit' (semi-implicit step) or 'euler' "
         "(the paper's explicit Euler at h)", 'Eq. 14-17; the discretisation is %s' % _IMPL,
         ('implicit', 'euler')),
    _num('observer_substeps', 'Observer sub-steps per control period', 'count',
         'Eq. 14-17; the discretisation is %s' % _IMPL, (1.0, 1000.0, False, False),
         'must be an integer in [1, 1000]', kind='int'),
    # --- SMC-INESO law ----------------------------------------------------------------------
    _num('tau1', 'Reaching-law gain tau1', PAPER_UNITS, 'Eq. 32, 51', _GT0, 'must be > 0',
         si='S sigma^2 R(s/S) (rad/s^3)'),
    _num('tau2', 'Reaching-law gain tau2', PAPER_UNITS, 'Eq. 32', _GT0, 'must be > 0',
         si='S sigma^2 R(s/S) (rad/s^3)'),
    _num('a', 'Reaching-law exponent a', 'dimensionless', 'Eq. 32, 51', _OPEN01,
         'must be in (0, 1)'),
    _num('b', 'Reaching-law exponent b', 'dimensionless', 'Eq. 32', _OPEN01,
         'must be in (0, 1)'),
    _num('phi', 'Boundary layer phi of sat(s)', PAPER_UNITS, 'Eq. 33, 53', _OPEN01,
         'must be in (0, 1)', si='|s| <= phi S (rad/s)'),
    _num('k', 'Adaptation gain k of the e4_hat and f_hat laws', PAPER_UNITS, 'Eq. 43-44',
         _GT0, 'must be > 0',
         si='e4_hat rate k sigma^3, f_hat rate k (1 - k4) f_nom^2 / (S^2 sigma)'),
    _num('k4', 'Gain split k4 of the input gain k4 f_hat', 'dimensionless', 'Eq. 44-45',
         _OPEN01, 'must be in (0, 1)'),
    _opt('k4_form', "Input gain the INESO assumes: 'consistent' (k4 f_hat, Eq. 45) or 'paper' "
         '(f_hat, Eq. 16 as printed)', 'Eq. 16, 45', ('consistent', 'paper')),
    _num('k5', 'Linear-surface gain k5', PAPER_UNITS, 'Eq. 49-50', _GT0, 'must be > 0',
         si="s = k5 e + e'/sigma (rad/s)"),
    _num('reach_exponent_max', 'Cap of |s|^a inside exp() of the reaching law',
         'dimensionless', 'Eq. 32; the bound is %s' % _IMPL, (0.0, EXP_MAX, True, False),
         'must be in (0, 700]'),
    _opt('literal_reaching', 'exp(|s|^a) unbounded, as printed (true/false)', 'Eq. 32'),
    _opt('adaptation_form', "f_hat law: 'normalized' (Lyapunov sign, normalised), 'lyapunov' "
         "(sign only) or 'literal' (as printed)", 'Eq. 44, 55',
         ('normalized', 'lyapunov', 'literal')),
    # --- INESO ------------------------------------------------------------------------------
    _num('w01', 'INESO base bandwidth w01', PAPER_UNITS, 'Eq. 16', (1.0, _INF, True, False),
         'must be > 1', si='w01 sigma (1/s)'),
    _num('k1', 'INESO exponent gain k1', 'dimensionless', 'Eq. 17', (1.0, K_MAX, False, False),
         'must be in [1, 100]'),
    _num('k2', 'INESO exponent gain k2', 'dimensionless', 'Eq. 17', (0.0, K_MAX, True, False),
         'must be in (0, 100]'),
    _num('k3', 'INESO exponent gain k3', 'dimensionless', 'Eq. 17', (0.0, K_MAX, True, False),
         'must be in (0, 100]'),
    _num('alpha1', 'INESO exponent alpha1 for |e2| < 1', 'dimensionless', 'Eq. 17',
         (-_INF, 0.0, False, True), 'must be < 0 (Eq. 17: alpha1 < alpha_j - 1 <= 0)'),
    _num('alpha2', 'INESO exponent alpha2 for |e2| >= 1', 'dimensionless', 'Eq. 17', _GT0,
         'must be > 0 (Eq. 17: alpha2 > alpha_j - 1)'),
    _num('lambda_max', 'Bound of the INESO gain lambda01 (None: automatic, '
         'observers.ineso_bounds)', 'dimensionless', 'Eq. 17; the bound is %s' % _IMPL,
         (1.0, _INF, True, False), 'must be > 1 (or None for the automatic bound)',
         automatic=True),
    _opt('literal_ineso', 'Eq. 17 unbounded, as printed (true/false)', 'Eq. 17'),
    _num('ineso_error_scale', 'INESO error scale E: |e2| = E S is the breakpoint |e2| = 1',
         'dimensionless (units of the speed scale S)', 'Eq. 17', _GT0,
         'must be > 0 (units of the speed scale S)'),
    _num('ineso_bandwidth_max', 'Bound of the INESO observer bandwidth w_base lambda01 (None: '
         'automatic, observers.ineso_bounds)', 'rad/s', 'Eq. 16-17; the bound is %s' % _IMPL, _GT0,
         'must be > 0 rad/s (or None for the automatic bound)', automatic=True),
    # --- LESO / NESO / ILESO ----------------------------------------------------------------
    _num('beta01', 'ESO gain beta01', PAPER_UNITS, 'Eq. 14-15', _GT0, 'must be > 0',
         si='beta01 sigma (1/s)'),
    _num('beta02', 'ESO gain beta02', PAPER_UNITS, 'Eq. 14-15', _GT0, 'must be > 0',
         si='beta02 sigma^2 (1/s^2)'),
    _num('beta03', 'ESO gain beta03', PAPER_UNITS, 'Eq. 14-15', _GT0, 'must be > 0',
         si='beta03 sigma^3 (1/s^3)'),
    _num('neso_alpha1', 'NESO fal exponent alpha1', 'dimensionless', 'Eq. 15', _HALF01,
         'must be in (0, 1]'),
    _num('neso_alpha2', 'NESO fal exponent alpha2', 'dimensionless', 'Eq. 15', _HALF01,
         'must be in (0, 1]'),
    _num('neso_alpha3', 'NESO fal exponent alpha3', 'dimensionless', 'Eq. 15', _HALF01,
         'must be in (0, 1]'),
    _num('neso_delta', 'NESO fal linear zone delta (normalised speed)', 'dimensionless',
         'Eq. 15', _OPEN01, 'must be in (0, 1)'),
    _num('w0_ileso', 'ILESO bandwidth w0', PAPER_UNITS,
         "Eq. 58 (ref. 10); not printed (the paper's w01 read for it)", _GT0, 'must be > 0',
         si='w0 sigma (1/s)'),
    # --- ASMC -------------------------------------------------------------------------------
    _num('tau21', 'ASMC reaching gain tau21', PAPER_UNITS, 'Eq. 53', _GT0, 'must be > 0',
         si='S sigma^2 R(s/S) (rad/s^3)'),
    _num('tau22', 'ASMC reaching gain tau22', PAPER_UNITS, 'Eq. 53', _GT0, 'must be > 0',
         si='S sigma^2 R(s/S) (rad/s^3)'),
    _num('a21', 'ASMC exponent a21', 'dimensionless', 'Eq. 53', _OPEN01, 'must be in (0, 1)'),
    _num('b21', 'ASMC exponent b21', 'dimensionless', 'Eq. 53', _OPEN01, 'must be in (0, 1)'),
    _num('k21', 'ASMC adaptation gain k21', PAPER_UNITS, 'Eq. 54-55', _GT0, 'must be > 0',
         si='gamma_hat rate k21 sigma^3, f_hat rate k21 f_nom^2 / (S^2 sigma)'),
    # --- ADRC / PD-ILESO --------------------------------------------------------------------
    _num('k31', 'ADRC proportional gain k31', PAPER_UNITS, 'Eq. 57', _GT0, 'must be > 0',
         si='k31 sigma^2 (1/s^2)'),
    _num('k32', 'ADRC derivative gain k32', PAPER_UNITS, 'Eq. 57', _GT0, 'must be > 0',
         si='k32 sigma (1/s)'),
    _num('kp', 'PD-ILESO proportional gain kp', PAPER_UNITS, 'Eq. 59', _GT0, 'must be > 0',
         si='kp sigma^2 (1/s^2)'),
    _num('kd', 'PD-ILESO derivative gain kd', PAPER_UNITS, 'Eq. 59', _GT0, 'must be > 0',
         si='kd sigma (1/s)'),
)

#: The table: parameter name -> :class:`Param`, in the order of the documentation.
PARAMETERS: Dict[str, Param] = {p.name: p for p in _TABLE}

#: Parameters whose value is an integer.
INTEGER_PARAMS = tuple(p.name for p in _TABLE if p.kind == 'int')
#: Options whose value is true or false.
BOOL_PARAMS = tuple(p.name for p in _TABLE if p.kind == 'bool')
#: Options whose value is one of a few names: name -> the names.
CHOICE_PARAMS = {p.name: p.choices for p in _TABLE if p.kind == 'choice'}
#: Parameters whose value may be None (the automatic bound).
AUTOMATIC_PARAMS = tuple(p.name for p in _TABLE if p.automatic)

#: Parameters every controller takes.
COMMON_PARAMS = ('h', 'h0', 'r', 'sigma', 'speed_scale', 'f_nominal', 'f_min', 'f_max',
                 'u_min', 'u_max', 'i_max', 'delta_l_hat', 'delta_r_hat',
                 'deadzone_smoothing', 'setpoint_max', 'anti_windup', 'literal_td',
                 'observer_method', 'observer_substeps')

#: Parameters of each observer kind (``Controller.observer_kind``).
OBSERVER_PARAMS = {
    'ineso': ('w01', 'k1', 'k2', 'k3', 'alpha1', 'alpha2', 'lambda_max', 'literal_ineso',
              'ineso_error_scale', 'ineso_bandwidth_max'),
    'leso': ('beta01', 'beta02', 'beta03'),
    'neso': ('beta01', 'beta02', 'beta03', 'neso_alpha1', 'neso_alpha2', 'neso_alpha3',
             'neso_delta'),
    'ileso': ('w0_ileso',),
}

#: Parameters also bound by a relation to another (:func:`check_relations`; ``k1``: the
#: design limit of :func:`roofbolter_control.health.check_design`, which depends on w01, k2,
#: k3, sigma, h and the INESO bounds).
RELATED_PARAMS = ('h', 'h0', 'f_min', 'f_nominal', 'f_max', 'u_min', 'u_max', 'neso_alpha1',
                  'neso_alpha2', 'neso_alpha3', 'k1')


def param(name: str) -> Param:
    """
    Return the table entry of parameter ``name``.

    Parameters
    ----------
    name : str
        A parameter name of :data:`PARAMETERS`.

    Returns
    -------
    Param
        Its entry.

    Raises
    ------
    ControllerParameterError
        ``name`` is not a parameter.
    """
    try:
        return PARAMETERS[name]
    except (KeyError, TypeError):
        raise ControllerParameterError('unknown parameter %r' % (name,)) from None


def param_rule(name: str) -> Optional[Tuple[float, float, bool, bool, str]]:
    """
    Return the rule of numeric parameter ``name``, or None for an option (bool or choice).

    Parameters
    ----------
    name : str
        A parameter name.

    Returns
    -------
    tuple or None
        ``(low, high, low_open, high_open, text)``: the value must be finite and inside the
        interval (an infinite end is unbounded; ``*_open`` excludes the end itself); ``text``
        is the rule as the error messages state it. None for an option or an unknown name.
    """
    p = PARAMETERS.get(name)
    if p is None or not p.numeric:
        return None
    return p.interval + (p.rule,)


def describe(name: str) -> str:
    """
    Return the one-paragraph description of parameter ``name`` (the ROS description's base).

    Parameters
    ----------
    name : str
        A parameter name.

    Returns
    -------
    str
        ``'<meaning>. Unit: <unit> (SI: <form>). Paper: <equation>. Rule: <rule>.'``

    Raises
    ------
    ControllerParameterError
        ``name`` is not a parameter.
    """
    p = param(name)
    unit = p.unit if p.unit != '-' else 'none (option)'
    if p.si:
        unit += '; SI: %s' % p.si
    return '%s. Unit: %s. Paper: %s. Rule: %s.' % (p.meaning, unit, p.equation, p.rule)


def in_rule(value: float, interval: Tuple[float, ...]) -> bool:
    """
    Tell whether ``value`` is finite and inside ``interval`` ``(low, high, low_open, high_open)``.

    Parameters
    ----------
    value : float
        The value.
    interval : tuple
        ``(low, high, low_open, high_open, ...)`` (further items ignored).

    Returns
    -------
    bool
        True when inside.
    """
    lo, hi, lo_open, hi_open = interval[:4]
    if not value - value == 0.0:
        return False
    if value < lo or (lo_open and value == lo):
        return False
    return not (value > hi or (hi_open and value == hi))


def check_value(name: str, value: Any) -> Any:
    """
    Validate one parameter value against its rule and return it normalised.

    Parameters
    ----------
    name : str
        A parameter name of :data:`PARAMETERS`.
    value : object
        The value: bool for a 'bool' option, one of the names for a 'choice', a number (or
        None where :attr:`Param.automatic`) otherwise.

    Returns
    -------
    object
        The value; a number as float (int for :data:`INTEGER_PARAMS`).

    Raises
    ------
    ControllerParameterError
        The value breaks the rule; the message names the parameter and the rule.
    """
    p = param(name)
    if p.kind == 'bool':
        if not isinstance(value, bool):
            raise ControllerParameterError('%s must be true or false, got %r' % (name, value))
        return value
    if p.kind == 'choice':
        if value not in p.choices:
            raise ControllerParameterError(
                '%s must be one of %s, got %r' % (name, ', '.join(p.choices), value))
        return value
    if p.automatic and value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ControllerParameterError('%s must be a number, got %r' % (name, value))
    try:
        v = float(value)
    except OverflowError:
        raise ControllerParameterError('%s must be finite, got %r' % (name, value)) from None
    integer = p.kind == 'int'
    if not in_rule(v, p.interval) or (integer and v != int(v)):
        raise ControllerParameterError('%s %s, got %r' % (name, p.rule, v))
    return int(v) if integer else v


def check_relations(p: Mapping[str, Any], observer_kind: Optional[str] = None) -> None:
    """
    Check the rules that bind two or more parameters of a complete parameter set.

    ``h0 > h`` (Eq. 13), ``f_min <= f_nominal <= f_max``, ``u_min < 0 < u_max`` and, for the
    NESO, ``neso_alpha3 < neso_alpha2 < neso_alpha1`` (Eq. 15).

    Parameters
    ----------
    p : mapping
        Every parameter of one controller.
    observer_kind : str or None
        The controller's observer kind ('ineso', 'leso', 'neso', 'ileso' or None).

    Raises
    ------
    ControllerParameterError
        A relation does not hold; the message names the parameters and their values.
    """
    def need(ok, msg):
        if not ok:
            raise ControllerParameterError(msg)
    need(p['h0'] > p['h'], 'h0 must be > h (Eq. 13), got h0 = %r, h = %r' % (p['h0'], p['h']))
    need(p['f_min'] <= p['f_nominal'] <= p['f_max'],
         'f_min <= f_nominal <= f_max required, got %r, %r, %r'
         % (p['f_min'], p['f_nominal'], p['f_max']))
    need(p['u_min'] < 0.0 < p['u_max'], 'u_min < 0 < u_max required, got %r, %r'
         % (p['u_min'], p['u_max']))
    if observer_kind == 'neso':
        need(p['neso_alpha3'] < p['neso_alpha2'] < p['neso_alpha1'],
             'neso_alpha3 < neso_alpha2 < neso_alpha1 required (Eq. 15), got %r, %r, %r'
             % (p['neso_alpha3'], p['neso_alpha2'], p['neso_alpha1']))
