"""Compensation of the valve dead zone (Eq. 7-9, Lewis et al., ref. 1).

The dead zone itself (Eq. 5-6) is the plant's (``roofbolter_plant.hydraulics.spool_position``);
the control core only inverts it.
"""

from typing import Any


def dead_zone_current(dz: Any, u: float) -> float:
    """
    Return the valve current (A) for the effective input ``u`` (A): Eq. 7-9 (one definition).

    ``dz`` is a :class:`DeadZoneCompensator` (or any object with its fields ``delta_l``,
    ``delta_r``, ``i_max``, ``smoothing``: the compiled loop passes a named tuple).

    Parameters
    ----------
    dz : DeadZoneCompensator
        The compensator (or its fields).
    u : float
        The effective input (A).
    """
    sm = dz.smoothing
    if u > 0.0:
        if u < sm:
            i = u * (1.0 + dz.delta_r / sm)
        else:
            i = u + dz.delta_r
    elif u < 0.0:
        if -u < sm:
            i = u * (1.0 - dz.delta_l / sm)
        else:
            i = u + dz.delta_l
    else:
        i = 0.0
    im = dz.i_max
    if i > im:
        return im
    if i < -im:
        return -im
    return i


class DeadZoneCompensator:
    """Dead-zone inverse, Eq. 7-9: the current for a desired effective input ``u`` (A).

    ::

        i = u + delta_hat_r   u > 0
            0                 u = 0
            u + delta_hat_l   u < 0,        then i clipped to [-i_max, i_max]

    With exact estimates (``delta_hat = delta``) the plant dead zone of Eq. 5-6 gives
    ``x_v = k_v u`` (until ``x_vmax``): Eq. 7 with ``delta_tilde = 0``. The residual
    ``delta_tilde^T (alpha_bar + beta_bar)`` of Eq. 7-9 for inexact estimates is part of the
    total disturbance estimated by the observer.

    ``smoothing`` (A, default 0 = the paper's discontinuous inverse) optionally replaces the
    jump at u = 0 by a linear blend over ``|u| < smoothing`` (``i = u (1 + delta_hat /
    smoothing)``), continuous at 0 and at ``|u| = smoothing``; documented variant, off by
    default.

    Parameters
    ----------
    delta_l, delta_r : float
        The dead zone's estimated left and right edges (A).
    i_max : float
        The current limit (A).
    smoothing : float, optional
        The width (A) of the smoothed inverse; 0: discontinuous.
    """

    def __init__(self, delta_l: float, delta_r: float, i_max: float,
                 smoothing: float = 0.0) -> None:
        if not delta_l <= 0.0 <= delta_r:
            raise ValueError('need delta_l <= 0 <= delta_r, got %r, %r' % (delta_l, delta_r))
        if not i_max > 0.0:
            raise ValueError('i_max must be > 0, got %r' % (i_max,))
        if not smoothing >= 0.0:
            raise ValueError('smoothing must be >= 0, got %r' % (smoothing,))
        self.delta_l = float(delta_l)
        self.delta_r = float(delta_r)
        self.i_max = float(i_max)
        self.smoothing = float(smoothing)

    def current(self, u: float) -> float:
        """Return the valve current, in A, for the effective input ``u`` (A)."""
        return dead_zone_current(self, u)
