"""Transition process: Han's discrete tracking differentiator (paper Eq. 12-13)."""

import math


def fhan(y_prime: float, x_d2: float, r: float, h0: float, literal: bool = False) -> float:
    """Return the fast control function u1 of Eq. 13 for the shifted error ``y_prime``.

    ``y_prime = x_d1 - x_d + h0 * x_d2`` (rad/s), ``x_d2`` (rad/s^2), ``r`` (rad/s^3) the
    acceleration bound, ``h0`` (s) the filter factor. The result is in rad/s^3 and
    ``|u1| <= r`` always.

    Han's form uses ``a1 = x_d2 + sgn(y') (a0 - d) / 2`` in the ``|y'| > d0`` branch; the
    paper prints ``a1 = x_d2 + (a0 - d) / 2`` (no sgn). ``literal=True`` keeps the printed
    form, which drives the state away from the target whenever ``y' < 0`` (a step up).

    Parameters
    ----------
    y_prime : float
        The shifted error (rad/s).
    x_d2 : float
        The transition process's rate (rad/s^2).
    r : float
        The acceleration bound (rad/s^3).
    h0 : float
        The filter factor (s).
    literal : bool, optional
        The printed ``a1`` (no sgn).
    """
    d = r * h0
    d0 = h0 * d
    if y_prime > d0 or y_prime < -d0:
        a0 = math.sqrt(d * d + 8.0 * r * abs(y_prime))
        if literal or y_prime > 0.0:
            a1 = x_d2 + 0.5 * (a0 - d)
        else:
            a1 = x_d2 - 0.5 * (a0 - d)
    else:
        a1 = x_d2 + y_prime / h0
    if a1 > d:
        return -r
    if a1 < -d:
        return r
    return -r * a1 / d


def td_step(x_d1: float, x_d2: float, x_d: float, h: float, r: float, h0: float,
            literal: bool = False) -> tuple[float, float, float]:
    """One step of ``h`` seconds of the transition process, Eq. 12-13 (the one definition).

    From ``x_d1`` (rad/s), ``x_d2`` (rad/s^2) toward the setpoint ``x_d`` (rad/s), with
    ``r`` (rad/s^3) and ``h0`` (s) as :func:`fhan`; returns ``(x_d1, x_d2, u1)`` after the
    step (u1 in rad/s^3).  :class:`TrackingDifferentiator` and the study engine's compiled
    loop both call it.

    Parameters
    ----------
    x_d1, x_d2 : float
        The state (rad/s, rad/s^2).
    x_d : float
        The setpoint (rad/s).
    h : float
        The step (s).
    r, h0, literal
        As :func:`fhan`.
    """
    u1 = fhan(x_d1 - x_d + h0 * x_d2, x_d2, r, h0, literal)
    return x_d1 + h * x_d2, x_d2 + h * u1, u1


class TrackingDifferentiator:
    """Second-order discrete transition process, Eq. 12-13 (Han's fhan).

    Equations (paper numbers)::

        x_d1(k+1) = x_d1(k) + h x_d2(k)                          (12)
        x_d2(k+1) = x_d2(k) + h u1
        d = r h0, d0 = h0 d, h0 > h                              (13)
        y' = x_d1 - x_d + h0 x_d2,  a0 = sqrt(d^2 + 8 r |y'|)
        a1 = x_d2 + sgn(y') (a0 - d) / 2   if |y'| > d0
             x_d2 + y' / h0                if |y'| <= d0
        u1 = -r sgn(a1)    if |a1| > d
             -r a1 / d     if |a1| <= d

    Paper preset: r = 1, h = 0.002, h0 = 0.01. The step ``h`` is the ``dt`` handed to
    :meth:`update` (the controller period), so only ``r`` and ``h0`` are parameters.

    Deviation: Eq. 13 as printed lacks ``sgn(y')`` in the ``|y'| > d0`` branch. Without it a
    step up (``y' < 0``) makes ``a1 > 0`` and ``u1 = -r``, accelerating away from the target;
    x_d1 runs away without bound (see ``test_transition.py``). The default is Han's form;
    ``literal=True`` keeps the printed form.

    Outputs: ``x_d1`` (rad/s, tracked reference), ``x_d2`` (rad/s^2) and ``u1`` (rad/s^3),
    the acceleration applied over the step, used as the feed-forward ``x''_d1``.

    Parameters
    ----------
    r, h0, literal
        As :func:`fhan`.
    """

    def __init__(self, r: float, h0: float, literal: bool = False) -> None:
        if not r > 0.0:
            raise ValueError('r must be > 0, got %r' % (r,))
        if not h0 > 0.0:
            raise ValueError('h0 must be > 0, got %r' % (h0,))
        self.r = float(r)
        self.h0 = float(h0)
        self.literal = bool(literal)
        self.x_d1 = 0.0
        self.x_d2 = 0.0
        self.u1 = 0.0

    def reset(self, x_d1: float = 0.0, x_d2: float = 0.0) -> None:
        """
        Put the transition process at rest at ``x_d1`` (rad/s).

        Parameters
        ----------
        x_d1 : float, optional
            The speed (rad/s).
        x_d2 : float, optional
            The rate (rad/s^2).
        """
        self.x_d1 = float(x_d1)
        self.x_d2 = float(x_d2)
        self.u1 = 0.0

    def update(self, x_d: float, h: float) -> tuple[float, float, float]:
        """Advance one step of ``h`` seconds toward the setpoint ``x_d`` (rad/s).

        Returns ``(x_d1, x_d2, u1)`` after the step.

        Parameters
        ----------
        x_d : float
            The setpoint (rad/s).
        h : float
            The step (s).
        """
        x_d1, x_d2, u1 = td_step(self.x_d1, self.x_d2, x_d, h, self.r, self.h0, self.literal)
        self.x_d1 = x_d1
        self.x_d2 = x_d2
        self.u1 = u1
        return x_d1, x_d2, u1
