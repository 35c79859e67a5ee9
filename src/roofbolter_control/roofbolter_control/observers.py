"""Extended state observers: LESO, NESO (fal, Eq. 14-15), INESO (Eq. 16-17), ILESO.

Every observer estimates the speed x2, the acceleration x3 and the total disturbance x4 of
the reduced model Eq. 11 from the measured speed and the applied input; gains are in the
paper's units, mapped to SI by the scales of :mod:`roofbolter_control.presets`.

Details: docs/modules.md, ``roofbolter_control.observers``.
"""

import collections
import math
from typing import Any
from typing import Tuple

from roofbolter_control.records import Constants


class ObserverDivergenceError(ArithmeticError):
    """Raised when an observer gain or state is no longer a finite number."""


def fal(e: float, alpha: float, delta: float) -> float:
    """Han's fal function, Eq. 15: ``|e|^alpha sgn(e)`` outside ``|e| <= delta``.

    Inside the linear zone ``fal = e / delta^(1 - alpha)``; continuous at ``|e| = delta``.
    """
    if e > delta or e < -delta:
        return math.copysign(abs(e) ** alpha, e)
    return e / delta ** (1.0 - alpha)


def fal_gain(e: float, alpha: float, delta: float) -> float:
    """Slope ``lambda_j(e) = fal(e, alpha, delta) / e`` of Eq. 19 (dimensionless)."""
    ae = abs(e)
    if ae > delta:
        return ae ** (alpha - 1.0)
    return delta ** (alpha - 1.0)


def ineso_exponent(e2: float, alpha1: float, alpha2: float) -> float:
    """Exponent ``|e2|^alpha`` of Eq. 17: ``alpha1`` below ``|e2| = 1``, ``alpha2`` above.

    Returns ``inf`` for ``e2 == 0`` when ``alpha1 < 0``.
    """
    ae = abs(e2)
    if ae < 1.0:
        if ae == 0.0:
            return math.inf if alpha1 < 0.0 else (1.0 if alpha1 == 0.0 else 0.0)
        return ae ** alpha1
    return ae ** alpha2


def ineso_gain(e2: float, k: float, alpha1: float, alpha2: float,
               exponent_max: float | None = None) -> float:
    """Adaptive gain ``exp(k ineso_exponent(e2, alpha1, alpha2))`` of Eq. 17 (dimensionless).

    ``exponent_max`` bounds ``|e2|^alpha`` (sound default, see :class:`ImprovedNESO`); with
    ``None`` the printed unbounded form is used and :class:`ObserverDivergenceError` is raised
    when the gain is not finite (``e2 -> 0`` with ``alpha1 < 0``) instead of returning inf/NaN.
    """
    g = ineso_exponent(e2, alpha1, alpha2)
    if exponent_max is not None and g > exponent_max:
        g = exponent_max
    x = k * g
    if not x < 709.0:
        raise ObserverDivergenceError(
            'INESO gain exp(%g * |e2|^alpha) overflows at e2 = %r' % (k, e2))
    return math.exp(x)


def implicit_step3(z2: float, z3: float, z4: float, y: float, bu: float, h: float,
                   l1: float, l2: float, l3: float) -> tuple[float, float, float]:
    """One semi-implicit step of a third-order ESO with frozen gains ``l1, l2, l3``.

    Solves the backward-Euler error injection exactly::

        z2+ = z2 + h (z3+ - l1 d),  z3+ = z3 + h (bu + z4+ - l2 d),  z4+ = z4 - h l3 d,
        d = z2+ - y

    Returns ``(z2+, z3+, z4+)``; ``y`` the measurement, ``bu`` the input, ``h`` the step (s).
    """
    d0 = z2 - y + h * z3 + h * h * (bu + z4)
    d = d0 / (1.0 + h * (l1 + h * (l2 + h * l3)))
    z4n = z4 - h * l3 * d
    z3n = z3 + h * (bu + z4n - l2 * d)
    return y + d, z3n, z4n


#: Observer kinds (:attr:`ExtendedStateObserver.kind`), the switch of :func:`observer_step`.
LESO, NESO, INESO, ILESO = 1, 2, 3, 4

#: Status codes of :func:`observer_step` (0: the step is valid).
OK = 0
#: The new state is not finite (the scalar observer raises ObserverDivergenceError).
NOT_FINITE = 1
#: The literal INESO gain overflows (ObserverDivergenceError).
LITERAL_GAIN = 2
#: ``**`` or ``exp`` overflowed: only compiled code gets here (Python raised OverflowError).
OVERFLOW = 3

#: The constants of an observer step, one record type for every kind (unused fields 0): SI
#: gains ``l1..l4`` (1/s .. 1/s^4) and ``b1..b3`` (1/s .. 1/s^3), the fal exponents
#: ``alphas`` and linear zone ``delta``, ``inv_s`` (s/rad, 1 / normalising speed), the INESO
#: ``k``, ``alpha1``, ``alpha2``, ``literal`` and ``exponent_max`` (dimensionless).
ObserverConstants = collections.namedtuple('ObserverConstants', (
    'kind', 'implicit', 'substeps', 'l1', 'l2', 'l3', 'l4', 'b1', 'b2', 'b3', 'alphas',
    'delta', 'inv_s', 'k', 'alpha1', 'alpha2', 'literal', 'exponent_max'))


class ObserverRecord(Constants):
    """The fields of :data:`ObserverConstants`, slotted (see records.Constants)."""

    __slots__ = ObserverConstants._fields
    tuple_type = ObserverConstants


def observer_constants(o: Any) -> ObserverRecord:
    """
    Return the constants of the observer ``o`` (its attributes, 0 if absent).

    Floats as floats, flags as bools, so the record has one type for every observer (the
    compiled loop is compiled once).
    """
    f = float
    return ObserverRecord(
        kind=int(o.kind), implicit=o.method == 'implicit', substeps=int(o.substeps),
        l1=f(getattr(o, 'l1', 0.0)), l2=f(getattr(o, 'l2', 0.0)), l3=f(getattr(o, 'l3', 0.0)),
        l4=f(getattr(o, 'l4', 0.0)), b1=f(getattr(o, 'b1', 0.0)), b2=f(getattr(o, 'b2', 0.0)),
        b3=f(getattr(o, 'b3', 0.0)),
        alphas=tuple(f(a) for a in getattr(o, 'alphas', (0.0, 0.0, 0.0))),
        delta=f(getattr(o, 'delta', 0.0)), inv_s=f(getattr(o, 'inv_s', 1.0)),
        k=tuple(f(a) for a in getattr(o, 'k', (0.0, 0.0, 0.0))),
        alpha1=f(getattr(o, 'alpha1', 0.0)), alpha2=f(getattr(o, 'alpha2', 0.0)),
        literal=bool(getattr(o, 'literal', False)),
        exponent_max=f(getattr(o, 'exponent_max', 0.0)))


def neso_gains(o: Any, e2: float) -> Tuple[float, float, float, float, int]:
    """NESO gains (Eq. 18-19) of ``o``: ``(l1, l2, l3, lambda_3, status)`` at ``e2`` (rad/s)."""
    en = abs(e2) * o.inv_s
    a1, a2, a3 = o.alphas
    dl = o.delta
    if en > dl:
        lam1 = en ** (a1 - 1.0)
        lam2 = en ** (a2 - 1.0)
        lam3 = en ** (a3 - 1.0)
    else:
        lam1 = dl ** (a1 - 1.0)
        lam2 = dl ** (a2 - 1.0)
        lam3 = dl ** (a3 - 1.0)
    return o.b1 * lam1, o.b2 * lam2, o.b3 * lam3, lam3, OK


def ineso_gains(o: Any, e2: float) -> Tuple[float, float, float, float, int]:
    """
    INESO gains (Eq. 17) of ``o``: ``(l1, l2, l3, lambda_01, status)`` at ``e2`` (rad/s).

    ``status`` is :data:`LITERAL_GAIN` when the literal form's ``exp(k3 |e2|^alpha)`` would
    overflow (so does a ``|e2|^alpha`` beyond e^709: the bounded form caps it at its
    ``exponent_max``), :data:`OVERFLOW` when ``exp`` overflowed.
    """
    en = abs(e2) * o.inv_s
    alpha = o.alpha1 if en < 1.0 else o.alpha2
    if en == 0.0:
        g = math.inf
    elif alpha * math.log(en) > 709.0:
        # |e2|^alpha beyond e^709 (e.g. alpha2 = 1e12): beyond any cap, without the
        # OverflowError Python's ** raises (compiled code: inf); capped or refused below
        g = math.inf
    else:
        g = en ** alpha
    k1, k2, k3 = o.k
    if o.literal:
        if not k3 * g < 709.0:
            return 0.0, 0.0, 0.0, 0.0, LITERAL_GAIN
    elif g > o.exponent_max:
        g = o.exponent_max
    x1 = k1 * g
    x2 = k2 * g
    x3 = k3 * g
    lam1 = math.exp(x1)
    lam2 = math.exp(x2)
    lam3 = math.exp(x3)
    if ((lam1 == math.inf and x1 < math.inf) or (lam2 == math.inf and x2 < math.inf)
            or (lam3 == math.inf and x3 < math.inf)):
        return 0.0, 0.0, 0.0, 0.0, OVERFLOW
    return o.b1 * lam1, o.b2 * lam2, o.b3 * lam3, lam1, OK


def observer_gains(o: Any, e2: float) -> Tuple[float, float, float, float, int]:
    """
    Return the SI injection gains ``(l1, l2, l3)``, the reported gain factor and a status.

    The gains of the observer of constants ``o`` (:class:`ObserverRecord`) for the error
    ``e2`` (rad/s): 1/s, 1/s^2, 1/s^3, dimensionless; status as :func:`ineso_gains`.
    """
    if o.kind == NESO:
        return neso_gains(o, e2)
    if o.kind == INESO:
        return ineso_gains(o, e2)
    return o.l1, o.l2, o.l3, 1.0, OK


def observer_step(o: Any, z2: float, z3: float, z4: float, z5: float, y: float, bu: float,
                  h: float, h3: float) -> Tuple[float, float, float, float, float, float, int]:
    """
    One step of ``h`` seconds of the observer of constants ``o`` (the one definition).

    ``z2..z5`` are the estimates x2_hat (rad/s), x3_hat (rad/s^2), x4_hat (rad/s^3) and the
    ILESO's x5_hat (rad/s^4); ``y`` the measured speed (rad/s), ``bu = f_hat u`` (rad/s^3)
    the input held over the step, ``h3 = h ** 3`` (s^3, computed by the caller: used by the
    ILESO only).  The scalar observers and the study engine's compiled loop both call it.

    Returns
    -------
    tuple
        ``(z2, z3, z4, z5, e2, gain, status)``: the new estimates, the error ``e2`` (rad/s)
        the gains were evaluated at, the reported gain factor and :data:`OK`,
        :data:`NOT_FINITE` (the non-finite new estimates), :data:`LITERAL_GAIN` or
        :data:`OVERFLOW` (the old estimates).
    """
    kind = o.kind
    if kind == ILESO:
        l1 = o.l1
        l2 = o.l2
        l3 = o.l3
        l4 = o.l4
        if o.implicit:
            d0 = z2 - y + h * z3 + h * h * (bu + z4) + h3 * z5
            d = d0 / (1.0 + h * (l1 + h * (l2 + h * (l3 + h * l4))))
            z5n = z5 - h * l4 * d
            z4n = z4 + h * (z5n - l3 * d)
            z3n = z3 + h * (bu + z4n - l2 * d)
            z2n = y + d
            e2 = d0
        else:
            n = o.substeps
            hs = h / n
            e2 = 0.0
            z2n, z3n, z4n, z5n = z2, z3, z4, z5
            for _ in range(n):
                e2 = z2n - y
                z2n, z3n, z4n, z5n = (z2n + hs * (z3n - l1 * e2),
                                      z3n + hs * (bu + z4n - l2 * e2),
                                      z4n + hs * (z5n - l3 * e2),
                                      z5n - hs * l4 * e2)
        if not z4n - z4n == 0.0:
            return z2n, z3n, z4n, z5n, e2, 1.0, NOT_FINITE
        return z2n, z3n, z4n, z5n, e2, 1.0, OK
    if o.implicit and kind == LESO:
        z2n, z3n, z4n = implicit_step3(z2, z3, z4, y, bu, h, o.l1, o.l2, o.l3)
        if not z4n - z4n == 0.0:
            return z2n, z3n, z4n, z5, z2n - y, 1.0, NOT_FINITE
        return z2n, z3n, z4n, z5, z2n - y, 1.0, OK
    if o.implicit:
        e2 = z2 - y + h * z3 + h * h * (bu + z4)
        l1, l2, l3, g, status = observer_gains(o, e2)
        if status != OK:
            return z2, z3, z4, z5, e2, g, status
        z2n, z3n, z4n = implicit_step3(z2, z3, z4, y, bu, h, l1, l2, l3)
    else:
        n = o.substeps
        hs = h / n
        e2 = 0.0
        g = 1.0
        z2n, z3n, z4n = z2, z3, z4
        for _ in range(n):
            e2 = z2n - y
            l1, l2, l3, g, status = observer_gains(o, e2)
            if status != OK:
                return z2, z3, z4, z5, e2, g, status
            z2n, z3n, z4n = (z2n + hs * (z3n - l1 * e2),
                             z3n + hs * (bu + z4n - l2 * e2),
                             z4n - hs * l3 * e2)
    if not (z4n - z4n == 0.0 and z2n - z2n == 0.0 and z3n - z3n == 0.0):
        return z2n, z3n, z4n, z5, e2, g, NOT_FINITE
    return z2n, z3n, z4n, z5, e2, g, OK


class ExtendedStateObserver:
    """Base class of the third-order observers (x2_hat, x3_hat, x4_hat).

    A subclass sets its :attr:`kind` and the gains its kind reads; the step is
    :func:`observer_step` on :attr:`constants` (what the study engine compiles too), the
    gains :func:`observer_gains`.  A new observer kind is a branch there.  ``method``
    ('implicit' or 'euler') and ``substeps`` (per control step) are the step's.
    """

    order = 3
    #: The kind the shared step :func:`observer_step` switches on (a subclass sets it).
    kind = 0

    def __init__(self, method: str = 'implicit', substeps: int = 1) -> None:
        if method not in ('implicit', 'euler'):
            raise ValueError("method must be 'implicit' or 'euler', got %r" % (method,))
        if int(substeps) < 1:
            raise ValueError('substeps must be >= 1, got %r' % (substeps,))
        self.method = method
        self.substeps = int(substeps)
        #: The constants of :func:`observer_step` (:class:`ObserverRecord`).
        self.constants = observer_constants(self)
        self.reset()

    def reset(self, y0: float = 0.0) -> None:
        """Start at rest at the measured speed ``y0`` (rad/s)."""
        self.x2_hat = float(y0)
        self.x3_hat = 0.0
        self.x4_hat = 0.0
        self.x5_hat = 0.0
        self.e2 = 0.0
        self.gain = math.nan

    def gains(self, e2: float) -> tuple[float, float, float, float]:
        """Return the SI gains ``(l1, l2, l3)`` (1/s, 1/s^2, 1/s^3) and the gain factor."""
        l1, l2, l3, g, status = observer_gains(self.constants, e2)
        if status != OK:
            raise self._error(status, e2, math.nan, math.nan, math.nan)
        return l1, l2, l3, g

    def _error(self, status, e2, z2, z3, z4):
        """Return the exception of a failed step (``status`` of :func:`observer_step`)."""
        if status == LITERAL_GAIN:
            return ObserverDivergenceError(
                'literal INESO gain exp(k3 |e2|^alpha) overflows at e2 = %r' % (e2,))
        if status == OVERFLOW:
            return OverflowError('%s gain overflows at e2 = %r' % (type(self).__name__, e2))
        return ObserverDivergenceError('%s state is not finite: x2=%r x3=%r x4=%r'
                                       % (type(self).__name__, z2, z3, z4))

    #: Attributes holding the SI gains (see :meth:`gain_values`).
    gain_names: tuple[str, ...] = ('l1', 'l2', 'l3')

    def gain_values(self) -> list[float]:
        """Return the SI injection gains and bounds of this observer (list of floats)."""
        return [getattr(self, n) for n in self.gain_names]

    def update(self, y: float, bu: float, h: float) -> None:
        """Advance the observer by ``h`` seconds (:func:`observer_step`).

        ``y`` is the measured speed (rad/s), ``bu = f_hat * u`` (rad/s^3) the input held over
        the step.

        Raises
        ------
        ObserverDivergenceError
            The new state is not finite, or the literal INESO gain overflows; the state is
            then unchanged.
        """
        z2, z3, z4, z5, e2, g, status = observer_step(
            self.constants, self.x2_hat, self.x3_hat, self.x4_hat, self.x5_hat, y, bu, h,
            h ** 3 if self.kind == ILESO else 0.0)
        if status != OK:
            raise self._error(status, e2, z2, z3, z4)
        self.e2 = e2
        self.gain = g
        self.x2_hat = z2
        self.x3_hat = z3
        self.x4_hat = z4
        self.x5_hat = z5


class LinearESO(ExtendedStateObserver):
    """Linear extended state observer: Eq. 14 with ``phi_j(e2) = e2`` (all alpha_j = 1).

    ``x2' = x3 - beta1 e2, x3' = b u + x4 - beta2 e2, x4' = -beta3 e2``, ``e2 = x2_hat - y``.
    Paper (SMC-INESO-LESO, ADRC): beta = [100, 600, 1000]. SI gains are
    ``[beta1 sigma, beta2 sigma^2, beta3 sigma^3]``. The paper's gamma_1 term of Eq. 14 is
    unknown and omitted (standard ESO). Reported gain factor: 1.  ``method``, ``substeps``:
    as :class:`ExtendedStateObserver`.
    """

    kind = LESO

    def __init__(self, beta1: float, beta2: float, beta3: float, sigma: float = 1.0,
                 method: str = 'implicit', substeps: int = 1) -> None:
        self.l1 = beta1 * sigma
        self.l2 = beta2 * sigma ** 2
        self.l3 = beta3 * sigma ** 3
        super().__init__(method, substeps)


class NonlinearESO(ExtendedStateObserver):
    """Nonlinear ESO with Han's fal, Eq. 14-15 (SMC-INESO-NESO).

    ``phi_j(e2) = fal(e2, alpha_j, delta)``; written as ``lambda_j(e2) e2`` (Eq. 18-19) so the
    semi-implicit step applies. Paper: ``beta1, beta2, beta3`` = [100, 600, 1000],
    ``alpha1, alpha2, alpha3`` = [1, 0.75, 0.5]; ``delta`` is not given in the paper (only
    0 < delta < 1): default 0.1 (normalised speed). In SI: ``phi_j = S fal(e2 / S, alpha_j,
    delta)``, ``S = speed_scale``, and gains ``beta_j sigma^j``. Reported gain factor: the
    slope ``lambda_3`` of the disturbance channel (Eq. 19).  ``method``, ``substeps``: as
    :class:`ExtendedStateObserver`.
    """

    kind = NESO

    def __init__(self, beta1: float, beta2: float, beta3: float, alpha1: float = 1.0,
                 alpha2: float = 0.75, alpha3: float = 0.5, delta: float = 0.1,
                 sigma: float = 1.0, speed_scale: float = 1.0, method: str = 'implicit',
                 substeps: int = 1) -> None:
        self.b1 = beta1 * sigma
        self.b2 = beta2 * sigma ** 2
        self.b3 = beta3 * sigma ** 3
        self.alphas = (float(alpha1), float(alpha2), float(alpha3))
        self.delta = float(delta)
        self.inv_s = 1.0 / speed_scale
        super().__init__(method, substeps)

    gain_names = ('b1', 'b2', 'b3', 'inv_s', 'delta')


#: Smallest dynamic range of the automatic INESO bound: lambda_max >= exp(3 k1), i.e. the
#: exponent |e2|^alpha of Eq. 17 may range over [1, 3] at least.
INESO_MIN_EXPONENT_RANGE = 3.0


def ineso_bounds(w01: float, k1: float, k2: float, k3: float, sigma: float, h: float,
                 substeps: int = 1, method: str = 'implicit',
                 lambda_max: float | None = None, bandwidth_max: float | None = None,
                 margin: float = 0.8) -> tuple[float, float, float]:
    """Return ``(w_base, lambda_max, bandwidth_max)`` of the INESO (1/s, -, rad/s).

    The observer runs at ``w = w_base lambda01`` with ``exp(k1) <= lambda01 <= lambda_max``
    (lambda01 is smallest, ``exp(k1)``, at ``|e2| = E``); ``beta_0j = [3 w_base, 3 w_base^2,
    w_base^3]`` of Eq. 16 with ``w_base`` in place of ``w01 sigma``.

    * ``bandwidth_max`` (rad/s): the largest observer bandwidth ``w_base lambda_max``.
      Automatic (None): ``max(1 / hs, exp(k1) w01 sigma)``, ``hs = h / substeps``: the
      explicit-Euler non-ringing limit ``w hs <= 1`` at the observer's own step (500 rad/s at
      h = 2 ms; paper units: lambda_max w01 = 83 x 6), or the bandwidth the INESO has at its
      minimum gain with the paper's base ``w01 sigma`` when that is higher (2200 rad/s on the
      hydraulic plant: the semi-implicit step has no stability limit, its triple discrete pole
      is ``1 / (1 + w h)``, and this is the bandwidth the earlier constant-gain default ran at).
    * ``lambda_max``: automatic (None): ``max(bandwidth_max / (w01 sigma),
      exp(3 k1))`` (83 in paper units, where preset paper sets 10; e^3 = 20.1 when the
      paper's base would leave no room for the gain to vary). For k other than k2 = 2 k1,
      k3 = 3 k1 the bound, automatic or given, is at most ``margin`` times the continuous
      Hurwitz limit ``9^(k1 / (k3 - k1 - k2))`` of the frozen observer (7.2 for k3 = 4), and
      never below ``exp(k1)``.
    * ``w_base = min(w01 sigma, bandwidth_max / lambda_max)``: the paper's base ``w01
      sigma`` unless that would put the largest gain past ``bandwidth_max``; then the base is
      lowered so the INESO keeps the dynamic range ``[exp(k1), lambda_max]`` (deviation,
      DEVIATIONS.md item 2-4).

    ``method`` is accepted for the callers' convenience (both schemes use the same bound).
    """
    w = w01 * sigma
    hs = h / substeps
    floor = math.exp(k1)
    if bandwidth_max is None:
        bandwidth_max = max(1.0 / hs, floor * w)
    if lambda_max is None:
        lambda_max = max(bandwidth_max / w, math.exp(INESO_MIN_EXPONENT_RANGE * k1))
    if not (k2 == 2.0 * k1 and k3 == 3.0 * k1):
        p = (k3 - k1 - k2) / k1
        if p > 0.0:
            lambda_max = min(lambda_max, margin * 9.0 ** (1.0 / p))
    lambda_max = max(lambda_max, floor)
    w_base = min(w, bandwidth_max / lambda_max)
    return w_base, float(lambda_max), float(bandwidth_max)


def ineso_lambda_limit(w01: float, k1: float, k2: float, k3: float, sigma: float, h: float,
                       substeps: int = 1, method: str = 'implicit',
                       margin: float = 0.8) -> float:
    """Return ``ineso_bounds(w01, k1, k2, k3, sigma, h, substeps, method, margin=margin)[1]``."""
    return ineso_bounds(w01, k1, k2, k3, sigma, h, substeps, method, margin=margin)[1]


class ImprovedNESO(ExtendedStateObserver):
    """Improved nonlinear ESO (INESO), Eq. 16-17.

    ::

        e2 = x2_hat - y
        x2' = x3 - beta01 lambda01(e2) e2
        x3' = f_hat u + x4 - beta02 lambda02(e2) e2                       (16)
        x4' = -beta03 lambda03(e2) e2
        lambda0j(e2) = exp(k_j |e2|^alpha1)  if |e2| < 1
                       exp(k_j |e2|^alpha2)  if |e2| >= 1                  (17)
        [beta01, beta02, beta03] = [3 w01, 3 w01^2, w01^3],  w01 > 1

    Paper: w01 = 6, ``alpha1`` = -0.75, ``alpha2`` = 0.5, k = [1, 2, 4] in Section 4; Remark 1 and
    the proof of Theorem 1 (which needs ``beta0j lambda0j = [3 w0, 3 w0^2, w0^3]`` with
    ``w0 = w01 lambda01``, i.e. lambda02 = lambda01^2, lambda03 = lambda01^3) require
    ``k2 = 2 k1, k3 = 3 k1``. Preset: k3 = 3 (deviation, measured: with k3 = 4 the frozen
    observer ``s^3 + 3 w0 s^2 + 3 w0^2 s + w0^3 lambda01`` has damping <= 0.36 at its minimum
    gain lambda01 = e and loses stability at lambda01 = 9). SI: ``w01 -> w01 sigma``, the
    error normalised by ``S = speed_scale``. The gamma_1 term is unknown and omitted.

    Deviation (sound default): with alpha1 = -0.75, ``lambda0j = exp(k_j |e2|^-0.75)`` grows
    without bound as e2 -> 0 (|e2| = 0.1: lambda01 = 276, lambda03 = 2e7 for k3 = 3; at 0:
    inf) and the discrete observer at h = 2 ms diverges. The exponent ``|e2|^alpha`` is
    capped at ``ln(lambda_max) / k1``, so ``lambda01 <= lambda_max`` and ``lambda0j <=
    lambda_max^(k_j / k1)`` (the channels keep the paper's ratios, Eq. 17 is unchanged below
    the cap and stays continuous at |e2| = E). Bounds (:func:`ineso_bounds`): the observer
    bandwidth ``w_base lambda01`` never exceeds ``bandwidth_max`` (automatic: the explicit
    non-ringing limit 1/h at the observer's step, or the paper base's minimum-gain bandwidth
    ``e w01 sigma`` if higher), the automatic lambda_max is at least ``exp(3 k1)``, and the
    base ``w_base = min(w01 sigma, bandwidth_max / lambda_max)``. In paper units this is the
    paper's base 6 and lambda_max = 83 (preset paper sets 10: noise, DEVIATIONS.md 18); on the
    hydraulic plant (sigma = 135 1/s) base 109.6 rad/s, lambda_max = e^3, bandwidth
    298-2200 rad/s (previously the gain sat at its floor e at every step). ``error_scale`` E
    (in units of S) is the error of Eq. 17's breakpoint ``|e2| = 1``: 1 in the paper; the
    hydraulic rule sets 0.1 rad/s (DEVIATIONS.md).
    ``literal=True`` keeps the unbounded form with base ``w01 sigma``; it raises
    :class:`ObserverDivergenceError` instead of producing NaN.
    Reported gain: lambda01.  ``h`` (s) is the control period, ``method`` and ``substeps``
    as :class:`ExtendedStateObserver`.
    """

    kind = INESO

    def __init__(self, w01: float, k1: float = 1.0, k2: float = 2.0, k3: float = 3.0,
                 alpha1: float = -0.75, alpha2: float = 0.5,
                 lambda_max: float | None = None, literal: bool = False, sigma: float = 1.0,
                 speed_scale: float = 1.0, h: float = 0.002, method: str = 'implicit',
                 substeps: int = 1, error_scale: float = 1.0,
                 bandwidth_max: float | None = None) -> None:
        self.k = (float(k1), float(k2), float(k3))
        self.alpha1 = float(alpha1)
        self.alpha2 = float(alpha2)
        self.inv_s = 1.0 / (speed_scale * error_scale)
        self.literal = bool(literal)
        if self.literal:
            w = w01 * sigma
            self.lambda_max = math.inf
            self.bandwidth_max = math.inf
        else:
            w, lam, wmax = ineso_bounds(w01, k1, k2, k3, sigma, h, substeps, method,
                                        lambda_max=lambda_max, bandwidth_max=bandwidth_max)
            self.lambda_max = lam
            self.bandwidth_max = wmax
        self.w_base = w
        self.b1 = 3.0 * w
        self.b2 = 3.0 * w * w
        self.b3 = w ** 3
        self.exponent_max = (math.log(self.lambda_max) / k1 if self.lambda_max > 1.0
                             else 0.0)
        # largest injection gain of the bounded form, beta03 lambda_max^(k3/k1) (1/s^3): an
        # OverflowError here rejects the parameters instead of every later step
        self.gain_max = 0.0 if self.literal else self.b3 * math.exp(self.k[2] * self.exponent_max)
        super().__init__(method, substeps)

    gain_names = ('b1', 'b2', 'b3', 'inv_s', 'w_base', 'lambda_max', 'bandwidth_max',
                  'gain_max')

    def gain_values(self) -> list[float]:
        """Return the SI gains and bounds (the literal form has no bounds: they are inf)."""
        names = self.gain_names[:5] if self.literal else self.gain_names
        return [getattr(self, n) for n in names]


class ImprovedLinearESO(ExtendedStateObserver):
    """Improved linear ESO of PD-ILESO (paper ref. 10), as implemented here.

    The body of ref. 10 (Zhang, Cheng, Guo, Entropy 2021, 23, 888) could not be retrieved
    (only its abstract: "by analysing the characteristics of the traditional linear ESO, an
    improved linear ESO is designed, with the purpose of improving the estimation performance
    of disturbances"). The documented form used here adds an integral-of-error channel to the
    LESO, i.e. a fourth state ``x5`` modelling the drift of the disturbance::

        x2' = x3 - l1 e2,  x3' = b u + x4 - l2 e2,  x4' = x5 - l3 e2,  x5' = -l4 e2

    so ``x4_hat`` has zero steady error for ramp-like disturbances (the LESO lags a ramp by
    ``3 x4' / w``). Gains by bandwidth parametrisation, all poles at ``-w0``:
    ``[4 w0, 6 w0^2, 4 w0^3, w0^4]``; SI ``w0 -> w0 sigma``. The paper gives no ILESO gain;
    preset ``w0 = 6`` = the paper's observer bandwidth w01 (measured: w0 = 25, i.e.
    ``l1 = 100`` = the LESO's beta01, puts 25 sigma = 3400 rad/s far past the sampling limit
    and PD-ILESO saturates 36 % of the time on the hydraulic plant; see DEVIATIONS.md).
    ``method``, ``substeps``: as :class:`ExtendedStateObserver`.
    """

    order = 4
    kind = ILESO

    def __init__(self, w0: float = 25.0, sigma: float = 1.0, method: str = 'implicit',
                 substeps: int = 1) -> None:
        w = w0 * sigma
        self.l1 = 4.0 * w
        self.l2 = 6.0 * w ** 2
        self.l3 = 4.0 * w ** 3
        self.l4 = w ** 4
        super().__init__(method, substeps)

    gain_names = ('l1', 'l2', 'l3', 'l4')
