"""Sliding surfaces (Eq. 29, 49) and reaching laws (Eq. 30-33).

A reaching law is written as ``s' = -R(s)``; the control laws add ``+R(s)`` to ``u0``.

Scaling (see :mod:`roofbolter_control.presets`): with time scale ``sigma`` (1/s) and speed
scale S (rad/s) the surfaces are ``s = e + sigma int(e) + e'/sigma`` (Eq. 29) and
``s = k5 e + e'/sigma`` (Eq. 49), in rad/s; a reaching law in SI is ``S sigma^2 R(s / S)``
(rad/s^3). With sigma = S = 1 both are the paper's formulas.
"""

import math

#: Default bound on the exponent ``|s|^a`` of the improved reaching law (Eq. 32):
#: ``exp(|s|^a) <= exp(20) = 4.9e8``. Unchanged for normalised ``|s| <= 400`` (a = 0.5), so
#: Theorem 2's ``exp(|s|^a) > |s|^a`` holds for ``|s|^a <= exp(20)``; it only prevents the
#: float overflow of ``exp`` (at ``|s|^a > 709``) and inf/NaN reaching the adaptation laws.
REACH_EXPONENT_MAX = 20.0


def integral_surface(e: float, e_int: float, e_dot: float, sigma: float = 1.0) -> float:
    """
    Integral PID sliding surface, Eq. 29: ``s = e + sigma int(e) + e' / sigma`` (rad/s).

    Parameters
    ----------
    e : float
        The tracking error (rad/s).
    e_int : float
        Its integral (rad).
    e_dot : float
        Its derivative (rad/s^2).
    sigma : float, optional
        The time scale (1 in paper units).
    """
    return e + sigma * e_int + e_dot / sigma


def linear_surface(e: float, e_dot: float, k5: float = 1.0, sigma: float = 1.0) -> float:
    """
    Linear sliding surface, Eq. 49: ``s = k5 e + e' / sigma`` (rad/s).

    Parameters
    ----------
    e : float
        The tracking error (rad/s).
    e_dot : float
        Its derivative (rad/s^2).
    k5 : float, optional
        The weight of the error.
    sigma : float, optional
        The time scale (1 in paper units).
    """
    return k5 * e + e_dot / sigma


def sgn(x: float) -> float:
    """Sign function, Eq. 4 (0 at 0)."""
    if x > 0.0:
        return 1.0
    if x < 0.0:
        return -1.0
    return 0.0


def sat(s: float, phi: float) -> float:
    """
    Boundary-layer saturation, Eq. 33: ``sgn(s)`` outside ``|s| <= phi``, else ``s/phi``.

    Parameters
    ----------
    s : float
        The sliding variable.
    phi : float
        The boundary-layer width, > 0.
    """
    if s > phi:
        return 1.0
    if s < -phi:
        return -1.0
    return s / phi


def isokinetic_reaching(s: float, tau1: float) -> float:
    """
    Isokinetic (constant rate) reaching law, Eq. 30: ``R(s) = tau1 sgn(s)``.

    Parameters
    ----------
    s : float
        The sliding variable.
    tau1 : float
        The reaching rate.
    """
    return tau1 * sgn(s)


def power_reaching(s: float, tau1: float, a: float) -> float:
    """
    Power reaching law, Eq. 31 and 51: ``R(s) = tau1 |s|^a sgn(s)``, 0 < a < 1.

    Parameters
    ----------
    s : float
        The sliding variable.
    tau1 : float
        The reaching rate.
    a : float
        The power, 0 < a < 1.
    """
    if s == 0.0:
        return 0.0
    return math.copysign(tau1 * abs(s) ** a, s)


def exponential_power_reaching(s: float, tau1: float, tau2: float, a: float, b: float,
                               phi: float,
                               exponent_max: float | None = REACH_EXPONENT_MAX) -> float:
    """Improved exponential-power reaching law, Eq. 32-33.

    ``R(s) = tau1 exp(|s|^a) sat(s) + tau2 |s|^b sgn(s)`` (``s^b`` is the odd power).
    ``exponent_max`` bounds ``|s|^a`` (``None`` keeps the printed unbounded form, which
    overflows to inf for ``|s|^a > 709``).

    Parameters
    ----------
    s : float
        The sliding variable.
    tau1, tau2 : float
        The rates of the exponential and the power term.
    a, b : float
        The powers of the exponential and the power term.
    phi : float
        The boundary-layer width of ``sat``.
    exponent_max : float or None, optional
        The bound of ``|s|^a`` (None: unbounded, as printed).
    """
    if s == 0.0:
        return 0.0
    ab = abs(s)
    g = ab ** a
    if exponent_max is not None and g > exponent_max:
        g = exponent_max
    return tau1 * math.exp(g) * sat(s, phi) + math.copysign(tau2 * ab ** b, s)


def asmc_reaching(s: float, tau21: float, tau22: float, a21: float, b21: float,
                  phi: float) -> float:
    """ASMC reaching term of Eq. 53 (without the feed-forward).

    ``tau21 |s|^(a21 sgn(|s|-1)) sat(s) + tau22 |s|^(b21 sgn(|s|-1)) s``; 0 at s = 0 (the
    limit, since ``|s|^-a21 sat(s) ~ |s|^(1-a21)/phi`` and ``|s|^-b21 s ~ |s|^(1-b21)``).

    Parameters
    ----------
    s : float
        The sliding variable.
    tau21, tau22 : float
        The rates of the two terms.
    a21, b21 : float
        Their powers.
    phi : float
        The boundary-layer width of ``sat``.
    """
    if s == 0.0:
        return 0.0
    ab = abs(s)
    if ab > 1.0:
        p1 = ab ** a21
        p2 = ab ** b21
    elif ab < 1.0:
        p1 = ab ** (-a21)
        p2 = ab ** (-b21)
    else:
        p1 = 1.0
        p2 = 1.0
    return tau21 * p1 * sat(s, phi) + tau22 * p2 * s


def reaching_time_bound(tau1: float, tau2: float, a: float, b: float, phi: float) -> float:
    """Theorem 2 bound on the reaching time, Eq. 36 as printed (time units of the law).

    ``t <= 2 phi / (tau1 2^((1 + a/2) a)) + 2 / (tau2 2^((1 + b)/2) (1 - b))``.

    Parameters
    ----------
    tau1, tau2 : float
        The rates of the exponential-power law (Eq. 32).
    a, b : float
        Its powers.
    phi : float
        Its boundary-layer width.
    """
    return (2.0 * phi / (tau1 * 2.0 ** ((1.0 + 0.5 * a) * a))
            + 2.0 / (tau2 * 2.0 ** (0.5 * (1.0 + b)) * (1.0 - b)))
