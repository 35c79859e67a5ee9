"""Adaptation laws, Eq. 43-44, with projection and anti-windup.

Anti-windup convention: ``saturation`` is +1 when the control ``u`` was clipped at its upper
limit, -1 at its lower limit, 0 otherwise. An integrator is frozen (for that step) when its
update would push the unclipped ``u`` further into the limit that clipped it.
"""


def error_adaptation(e4_hat: float, gain: float, s: float, h: float,
                     saturation: int = 0) -> float:
    """One explicit-Euler step of Eq. 43 (the one definition): the new ``e4_hat`` (rad/s^3).

    ``e4_hat' = gain s`` (``gain`` in rad/s^3 per (rad/s) per second, ``s`` in rad/s, ``h``
    in s), frozen when ``saturation * rate > 0`` (the update would deepen the clipping).

    Parameters
    ----------
    e4_hat : float
        The estimate before the step (rad/s^3).
    gain : float
        The adaptation gain.
    s : float
        The sliding variable (rad/s).
    h : float
        The step (s).
    saturation : int, optional
        The side the control is clipped at (-1, 0, 1).
    """
    rate = gain * s
    if saturation * rate > 0.0:
        return e4_hat
    return e4_hat + h * rate


def gain_adaptation(f_hat: float, gain: float, u: float, s: float, h: float, saturation: int,
                    literal: bool, normalization: float, f_min: float, f_max: float) -> float:
    """One explicit-Euler step of Eq. 44 (the one definition): the new ``f_hat``.

    ``f_hat`` in (rad/s^3)/A, ``u`` (A), ``s`` (rad/s), ``h`` (s); the law, the projection
    onto ``[f_min, f_max]`` and the anti-windup of :class:`GainAdaptation`.

    Parameters
    ----------
    f_hat : float
        The estimate before the step ((rad/s^3)/A).
    gain : float
        The adaptation gain.
    u : float
        The control (A).
    s : float
        The sliding variable (rad/s).
    h : float
        The step (s).
    saturation : int
        The side the control is clipped at (-1, 0, 1).
    literal : bool
        The printed sign.
    normalization : float
        ``f_nom / (S sigma^2)`` (1/A), 0 for none.
    f_min, f_max : float
        The projection's bounds ((rad/s^3)/A).
    """
    rate = gain * u * s
    if not literal:
        rate = -rate
        if normalization:
            un = normalization * u
            rate /= 1.0 + un * un
    if saturation != 0 and rate < 0.0:
        return f_hat
    f = f_hat + h * rate
    if f < f_min:
        f = f_min
    elif f > f_max:
        f = f_max
    return f


class ErrorAdaptation:
    """Estimate ``e4_hat`` of the observer error ``x4_hat - x4``, Eq. 43: ``e4_hat' = k s``.

    SI form ``e4_hat' = k sigma^3 s`` (rad/s^3 per second; ``s`` in rad/s), paper: k = 1.
    ``e4_hat`` enters ``u0`` with a + sign, so it raises ``u`` when it grows: frozen while
    ``u`` is clipped high and ``s > 0`` (or clipped low and ``s < 0``). Explicit Euler.
    """

    def __init__(self, gain: float) -> None:
        self.gain = float(gain)
        self.e4_hat = 0.0

    def reset(self, e4_hat: float = 0.0) -> None:
        """Restart the estimate at ``e4_hat`` (rad/s^3)."""
        self.e4_hat = float(e4_hat)

    def update(self, s: float, h: float, saturation: int = 0) -> float:
        """
        Advance by ``h`` (s) with the sliding variable ``s`` (rad/s); return e4_hat.

        Parameters
        ----------
        s : float
            The sliding variable (rad/s).
        h : float
            The step (s).
        saturation : int, optional
            The side the control is clipped at (-1, 0, 1).
        """
        self.e4_hat = error_adaptation(self.e4_hat, self.gain, s, h, saturation)
        return self.e4_hat


class GainAdaptation:
    """Estimate ``f_hat`` of the uncertain gain f, Eq. 44, projected onto [f_min, f_max].

    Printed: ``f_hat' = k (1 - k4) u s`` (``literal=True``). Default (sound):
    ``f_hat' = -gamma u s`` with ``gamma = k (1 - k4)`` (the paper's magnitude), derived from

        V = s^2 / 2 + (f_hat - f)^2 / (2 gamma),
        s' = e' + e + x''_d1 - f u - x4 = (...) + (f_hat - f) u - f_hat u,

    whose cross term ``s (f_hat - f) u`` is cancelled by ``(f_hat - f) f_hat' / gamma`` only
    for ``f_hat' = -gamma u s`` (the same sign as the ASMC law, Eq. 55). The printed sign
    raises f_hat whenever ``u s > 0``, i.e. shrinks ``u`` exactly when the loop needs more,
    and f_hat drifts to its bound while the loop degrades (measured in DEVIATIONS.md).

    SI form: ``f_hat' = -gamma f_nom^2 / (S^2 sigma) u s`` ((rad/s^3)/A per second). Projection
    keeps f_hat in [f_min, f_max] (f_min > 0 so ``u = (u0 - x4_hat) / (k4 f_hat)`` stays
    finite). Anti-windup: a smaller f_hat enlarges ``|u|``, so while ``u`` is clipped a
    decrease is not applied. Explicit Euler.

    ``normalization`` (1/A, default 0 = off) gives the normalised-gradient form
    ``f_hat' = -gamma u s / (1 + (n u)^2)`` (Ioannou and Sun, Robust Adaptive Control, 1996,
    Sec. 4.3.4): with ``n = f_nom / (S sigma^2)`` the normalised input is ``u_n = n u`` and the
    law is the paper's for |u_n| << 1. Its equivalent integral gain on s, relative to Eq. 43,
    is ``k4 (1 - k4) u_n^2 / (1 + u_n^2) <= k4 (1 - k4)`` instead of ``k4 (1 - k4) u_n^2``
    (about 170 on the hydraulic plant, where u_n ~ 30): see DEVIATIONS.md.

    Parameters
    ----------
    gain : float
        The adaptation gain.
    f_min, f_max : float
        The projection's bounds ((rad/s^3)/A).
    f0 : float
        The start value ((rad/s^3)/A).
    literal : bool, optional
        The printed sign.
    normalization : float, optional
        ``f_nom / (S sigma^2)`` (1/A), 0 for none.
    """

    def __init__(self, gain: float, f_min: float, f_max: float, f0: float,
                 literal: bool = False, normalization: float = 0.0) -> None:
        if not 0.0 < f_min <= f_max:
            raise ValueError('need 0 < f_min <= f_max, got %r, %r' % (f_min, f_max))
        self.gain = float(gain)
        self.f_min = float(f_min)
        self.f_max = float(f_max)
        self.f0 = min(max(float(f0), self.f_min), self.f_max)
        self.literal = bool(literal)
        self.normalization = float(normalization)
        self.f_hat = self.f0

    def reset(self, f_hat: float | None = None) -> None:
        """Restart the estimate at ``f_hat`` (projected; None: at f0)."""
        self.f_hat = self.f0 if f_hat is None else min(max(float(f_hat), self.f_min),
                                                       self.f_max)

    def update(self, u: float, s: float, h: float, saturation: int = 0) -> float:
        """
        Advance by ``h`` (s) with ``u`` (A) and ``s`` (rad/s); return f_hat.

        Parameters
        ----------
        u : float
            The control (A).
        s : float
            The sliding variable (rad/s).
        h : float
            The step (s).
        saturation : int, optional
            The side the control is clipped at (-1, 0, 1).
        """
        self.f_hat = gain_adaptation(self.f_hat, self.gain, u, s, h, saturation, self.literal,
                                     self.normalization, self.f_min, self.f_max)
        return self.f_hat
