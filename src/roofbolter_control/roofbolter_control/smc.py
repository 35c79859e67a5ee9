"""The sliding-mode family: SMC-INESO (Eq. 12-45), its five ablations and ASMC (Eq. 52-55).

The part they share is written once in :class:`AdaptiveSlidingMode`: errors from the observer
estimates, the sliding surface (Eq. 29 or 49, :mod:`roofbolter_control.sliding`), the two
adaptive estimates (a disturbance estimate, e4_hat of Eq. 43 or gamma_hat of Eq. 54, and the
input gain f_hat of Eq. 44/55 projected onto [f_min, f_max]) with conditional integration
while u is clipped, and the bumpless transfer into the disturbance estimate.
"""

import math
from typing import cast
from typing import Tuple

from roofbolter_control import si
from roofbolter_control.adaptation import ErrorAdaptation
from roofbolter_control.adaptation import GainAdaptation
from roofbolter_control.base import Controller
from roofbolter_control.base import NAN
from roofbolter_control.laws import ASMC
from roofbolter_control.laws import law_constants
from roofbolter_control.laws import SMC
from roofbolter_control.observers import ExtendedStateObserver


class AdaptiveSlidingMode(Controller):
    """Shared part of SMC-INESO and ASMC (not registered itself).

    A subclass sets :attr:`surface` ('integral', Eq. 29, or 'linear', Eq. 49),
    :attr:`d_sign` (+1: the disturbance estimate d_hat enters ``u0`` with a plus sign, as
    e4_hat of Eq. 42; -1: it is subtracted from ``u0``, as gamma_hat of Eq. 52) and builds,
    in ``_build_law``, :attr:`d_adapt` (an :class:`~roofbolter_control.adaptation.
    ErrorAdaptation`) and :attr:`f_adapt` (a :class:`~roofbolter_control.adaptation.
    GainAdaptation`) with :meth:`_build_adaptation`: they hold the laws' gains and bounds;
    ``_d`` (rad/s^3) and ``_f`` ((rad/s^3)/A) are the present estimates, which the step
    (:func:`roofbolter_control.laws.control_step`) advances.
    """

    surface = 'integral'
    d_sign = 1
    adaptation = True
    #: Input gain the observer assumes, times f_hat (1: the observer is fed f_hat u).
    obs_gain = 1.0

    def _build_adaptation(self, d_gain, f_gain, literal=False):
        p = self._params
        fn = p['f_nominal']
        self.d_adapt = ErrorAdaptation(d_gain)
        form = p['adaptation_form']
        self.f_adapt = GainAdaptation(f_gain, p['f_min'], p['f_max'], fn, literal=literal,
                                      normalization=(si.f_normalization(fn, self.S, self.sigma)
                                                     if form == 'normalized' else 0.0))

    def _state_names(self):
        return Controller._state_names(self) + ('_d', '_f')

    def _law_gains(self):
        fa = self.f_adapt
        return [self.d_adapt.gain, fa.gain, fa.normalization, fa.f0]

    def _reset_law(self):
        self.d_adapt.reset()
        self.f_adapt.reset()
        self._d = 0.0
        self._f = self.f_adapt.f_hat

    def _adaptive_constants(self):
        """Return the LawConstants fields of the two estimates (Eq. 43-44 or 54-55)."""
        fa = self.f_adapt
        c = self._common_constants()
        c.update(adaptation=self.adaptation, d_sign=self.d_sign, e_gain=self.d_adapt.gain,
                 f_gain=fa.gain, f_min=fa.f_min, f_max=fa.f_max, f_literal=fa.literal,
                 f_norm=fa.normalization)
        return c

    def _absorb(self, delta_u0):
        if not self.adaptation:
            self.bias += delta_u0
        elif self.d_sign > 0:
            self._d += delta_u0
        else:
            self._d -= delta_u0

    def _component_values(self):
        c = Controller._component_values(self)
        c['s'] = self.s
        c['e_int'] = self.e_int if self.surface == 'integral' else NAN
        c['f_hat'] = self._f
        return c


class SlidingModeINESO(AdaptiveSlidingMode):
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
    own_params: Tuple[str, ...] = ('tau1', 'tau2', 'a', 'b', 'phi', 'k', 'k4', 'k4_form',
                                   'reach_exponent_max', 'literal_reaching', 'adaptation_form')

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
        self._build_adaptation(si.e4_rate(p['k'], sig),
                               si.smc_f_rate(p['k'], p['k4'], p['f_nominal'], self.S, sig),
                               literal=p['adaptation_form'] == 'literal')
        self.e4_adapt = self.d_adapt

    def _transfer_model(self, old_params):
        # the observer's input gain k4 f_hat (consistent form) changed: keep its predicted
        # acceleration rate obs_gain f_hat u + x4_hat, so the next step sees no jump
        old_gain = old_params['k4'] if old_params['k4_form'] == 'consistent' else 1.0
        if old_gain != self.obs_gain:
            o = cast(ExtendedStateObserver, self.observer)     # every law has one
            o.x4_hat += (old_gain - self.obs_gain) * self._f * self.u

    def _law_constants(self):
        c = self._adaptive_constants()
        c.update(kind=SMC, integral_surface=self.surface == 'integral',
                 exp_reaching=self.reaching == 'exponential_power', tau1=self.tau1,
                 tau2=self.tau2, a=self.a, b=self.b_pow, phi=self.phi,
                 exp_max=math.inf if self.exp_max is None else self.exp_max, k4=self.k4,
                 k5=self.k5, obs_gain=self.obs_gain)
        return law_constants(**c)

    def _denominator(self):
        return self.k4 * self._f

    def _component_values(self):
        c = AdaptiveSlidingMode._component_values(self)
        c['e4_hat'] = self._d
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


class AdaptiveSMC(AdaptiveSlidingMode):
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
    d_sign = -1
    own_params = ('tau21', 'tau22', 'a21', 'b21', 'k21', 'phi', 'adaptation_form')

    def _build_law(self):
        p = self._params
        sig = self.sigma
        self._build_adaptation(si.gamma_rate(p['k21'], sig),
                               si.asmc_f_rate(p['k21'], p['f_nominal'], self.S, sig))
        self.g_adapt = self.d_adapt
        self.law = (p['tau21'], p['tau22'], p['a21'], p['b21'], p['phi'])

    def _law_constants(self):
        t21, t22, a21, b21, phi = self.law
        c = self._adaptive_constants()
        c.update(kind=ASMC, integral_surface=True, tau1=t21, tau2=t22, a=a21, b=b21, phi=phi,
                 obs_gain=self.obs_gain)
        return law_constants(**c)

    def _denominator(self):
        return self._f

    def _component_values(self):
        c = AdaptiveSlidingMode._component_values(self)
        c['x4_hat'] = NAN
        c['observer_input'] = NAN
        c['e4_hat'] = NAN
        return c
