"""The SI gains of the scaling rule: the one definition the controllers and reports use.

The paper designs in unit time, unit speed and unit input gain; with the time scale ``sigma``
(1/s), the speed scale ``S`` (rad/s) and the nominal gain ``f_nom`` ((rad/s^3)/A) of the rule
in :mod:`roofbolter_control.presets` a paper gain maps to the SI gain below. With sigma = S =
f_nom = 1 each is the paper's gain. The observers' injection gains (beta_j sigma^j, w sigma)
are defined in :mod:`roofbolter_control.observers`, where they are used.
"""


def td_acceleration(r: float, speed_scale: float, sigma: float) -> float:
    """
    Return the transition process's acceleration bound ``r S sigma^2`` (rad/s^3), Eq. 13.

    Parameters
    ----------
    r : float
        The acceleration bound (paper units).
    speed_scale : float
        S (rad/s).
    sigma : float
        The time scale.
    """
    return r * speed_scale * sigma ** 2


def u0_scale(speed_scale: float, sigma: float) -> float:
    """
    Return the scale ``S sigma^2`` (rad/s^3) of a reaching law ``S sigma^2 R(s/S)``, Eq. 42.

    Parameters
    ----------
    speed_scale : float
        S (rad/s).
    sigma : float
        The time scale.
    """
    return speed_scale * sigma ** 2


def e4_rate(k: float, sigma: float) -> float:
    """
    Return the rate ``k sigma^3`` (1/s^3) of ``e4_hat' = k sigma^3 s``, Eq. 43.

    Parameters
    ----------
    k : float
        The paper's adaptation gain.
    sigma : float
        The time scale.
    """
    return k * sigma ** 3


def smc_f_rate(k: float, k4: float, f_nominal: float, speed_scale: float,
               sigma: float) -> float:
    """Return the rate ``k (1 - k4) f_nom^2 / (S^2 sigma)`` of the f_hat law, Eq. 44.

    Unit ((rad/s^3)/A)^2 / ((rad/s)^2 / s): ``f_hat' = -rate u s`` in (rad/s^3)/A/s.

    Parameters
    ----------
    k, k4 : float
        The paper's adaptation gain and k4.
    f_nominal : float
        The nominal gain ((rad/s^3)/A).
    speed_scale : float
        S (rad/s).
    sigma : float
        The time scale.
    """
    return k * (1.0 - k4) * f_nominal * f_nominal / (speed_scale * speed_scale * sigma)


def f_normalization(f_nominal: float, speed_scale: float, sigma: float) -> float:
    """
    Return ``f_nom / (S sigma^2)`` (1/A): ``u_n`` of the normalised f_hat law, Eq. 44, 55.

    Parameters
    ----------
    f_nominal : float
        The nominal gain ((rad/s^3)/A).
    speed_scale : float
        S (rad/s).
    sigma : float
        The time scale.
    """
    return f_nominal / (speed_scale * sigma * sigma)


def gamma_rate(k21: float, sigma: float) -> float:
    """
    Return the signed rate ``-k21 sigma^3`` (1/s^3) of ``gamma_hat' = -rate s``, Eq. 54.

    Parameters
    ----------
    k21 : float
        The paper's adaptation gain.
    sigma : float
        The time scale.
    """
    return -k21 * sigma ** 3


def asmc_f_rate(k21: float, f_nominal: float, speed_scale: float, sigma: float) -> float:
    """
    Return the rate ``k21 f_nom^2 / (S^2 sigma)`` of the ASMC f_hat law, Eq. 55.

    Parameters
    ----------
    k21 : float
        The paper's adaptation gain.
    f_nominal : float
        The nominal gain ((rad/s^3)/A).
    speed_scale : float
        S (rad/s).
    sigma : float
        The time scale.
    """
    return k21 * f_nominal * f_nominal / (speed_scale * speed_scale * sigma)


def pd_gains(kp: float, kd: float, sigma: float) -> tuple[float, float]:
    """
    Return the SI gains ``(kp sigma^2 (1/s^2), kd sigma (1/s))`` of Eq. 57 and Eq. 59.

    Parameters
    ----------
    kp, kd : float
        The paper's gains.
    sigma : float
        The time scale.
    """
    return kp * sigma * sigma, kd * sigma
