"""A test double of the reduced model, Eq. 11, so the control tests need no plant package."""


class TripleIntegrator:
    """``x1' = x2, x2' = x3, x3' = f u + gamma`` with constant f ((rad/s^3)/A), gamma (rad/s^3).

    :meth:`step` holds ``u`` (A) over ``dt`` (s) and integrates exactly (old x2, x3 on the
    right): ``x3 += c dt, x2 += x3 dt + c dt^2 / 2, x1 += x2 dt + x3 dt^2 / 2 + c dt^3 / 6``,
    ``c = f u + gamma``.
    """

    def __init__(self, f=1.0, gamma=0.0):
        self.f = float(f)
        self.gamma = float(gamma)
        self.x1 = self.x2 = self.x3 = 0.0

    @property
    def speed(self):
        """x2 (rad/s)."""
        return self.x2

    def step(self, u, dt):
        c = self.f * u + self.gamma
        x2, x3 = self.x2, self.x3
        self.x1 += x2 * dt + x3 * dt * dt / 2.0 + c * dt ** 3 / 6.0
        self.x2 += x3 * dt + c * dt * dt / 2.0
        self.x3 += c * dt
