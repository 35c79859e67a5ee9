"""The linear family: ADRC (Eq. 56-57, ref. 9) and PD-ILESO (Eq. 58-59, ref. 10).

Both are ``u = (u0 - x4_hat) / f0`` with a PD law ``u0 = kp_si e + kd_si e'`` on the
observer's errors; they differ in the observer and in the names of the two gains.
"""

from roofbolter_control import si
from roofbolter_control.base import Controller
from roofbolter_control.laws import law_constants
from roofbolter_control.laws import LINEAR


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

    #: The proportional and derivative gains of the law, in paper units.
    pd_params = ('k31', 'k32')

    def _build_law(self):
        p = self._params
        kp, kd = self.pd_params
        self.kp_si, self.kd_si = si.pd_gains(p[kp], p[kd], self.sigma)
        self.f0 = p['f_nominal']

    def _law_gains(self):
        return [self.kp_si, self.kd_si, self.f0]

    def _law_constants(self):
        c = self._common_constants()
        c.update(kind=LINEAR, kp=self.kp_si, kd=self.kd_si, f0=self.f0)
        return law_constants(**c)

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

    pd_params = ('kp', 'kd')
