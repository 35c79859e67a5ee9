"""
Which plant session a controller follows, when two plants speak in one namespace.

A plant session is an ``epoch`` (new each time a plant starts). The controller follows one
and holds the measurements and setpoints of a second plant in the same namespace, so it
never drives one plant to the other's setpoint.

Details: docs/modules.md, ``roofbolter_control.sessions``.
"""

from typing import Any
from typing import Dict
from typing import List
from typing import Optional
from typing import Tuple

SESSION_QUIET = 1.0
"""Wall time without a measurement of the followed plant session before a measurement of
another session (epoch) counts as a new plant, not a second one (s)."""

HELD_PER_EPOCH = 64
"""Inputs (setpoints, statuses) held per other epoch; the oldest go first (count)."""

HELD_EPOCHS = 4
"""Other epochs whose inputs are held; the least recently heard goes first (count)."""


class SessionFollower:
    """
    Follow one plant session; hold what the others publish.

    Parameters
    ----------
    quiet : float
        Silence of the followed session (s) after which another epoch is a restarted plant.
    per_epoch : int
        Inputs held per other epoch (count).
    epochs : int
        Other epochs held at once (count).
    """

    def __init__(self, quiet: float = SESSION_QUIET, per_epoch: int = HELD_PER_EPOCH,
                 epochs: int = HELD_EPOCHS) -> None:
        if not quiet > 0.0:
            raise ValueError('quiet must be > 0 s, got %r' % (quiet,))
        if per_epoch < 1 or epochs < 1:
            raise ValueError('per_epoch and epochs must be >= 1, got %r, %r'
                             % (per_epoch, epochs))
        self.quiet = float(quiet)
        self.per_epoch = int(per_epoch)
        self.epochs = int(epochs)
        self.epoch: Optional[int] = None      # the followed session
        self.heard_at: Optional[float] = None  # monotonic s of its last measurement
        self.foreign = 0                      # measurements of another live session (count)
        self.held = 0                         # inputs of unfollowed sessions held (count)
        self._held: Dict[int, List[Any]] = {}
        self._applied_last: Optional[int] = None  # epoch of the last input before a session

    def _live_other(self, epoch: int, now: float) -> bool:
        """Tell whether ``epoch`` is not followed while the followed session is live."""
        return (self.epoch is not None and epoch != self.epoch and self.heard_at is not None
                and now - self.heard_at < self.quiet)

    def measurement(self, epoch: int, now: float) -> Tuple[bool, List[Any]]:
        """
        Take a measurement of ``epoch`` at ``now`` (s).

        Parameters
        ----------
        epoch : int
            The measurement's plant session.
        now : float
            The time it was received (s, monotonic).

        Returns
        -------
        (foreign, released) : (bool, list)
            ``foreign``: True = a second plant's measurement, drop it. ``released``: the
            inputs held for ``epoch`` when it becomes the followed session (apply them, in
            order, before the measurement), else empty.
        """
        if self._live_other(epoch, now):
            self.foreign += 1
            return True, []
        released: List[Any] = []
        if epoch != self.epoch:
            released = self._held.pop(epoch, [])
            if self.epoch is None and self._applied_last in (0, None, epoch):
                released = []                  # what this plant published is in force
        self.epoch = epoch
        self.heard_at = now
        return False, released

    def heard(self, now: float) -> None:
        """Count the followed session as heard at ``now`` (s): the caller held it meanwhile."""
        if self.epoch is not None:
            self.heard_at = now

    def other_input(self, epoch: int, item: Any) -> bool:
        """
        Take a setpoint or status ``item`` published by plant session ``epoch``.

        Returns True if it applies now (epoch 0, the followed session, or none followed yet);
        False if it is held for ``epoch`` (released by :meth:`measurement` when that epoch is
        followed: a restarted plant's first measurement after ``quiet`` s of silence).

        Parameters
        ----------
        epoch : int
            The plant session that published it.
        item : object
            The setpoint or status, held as given.
        """
        if self.epoch is None:
            self._applied_last = epoch
            if epoch:
                self._keep(epoch, item)
            return True
        if epoch == 0 or epoch == self.epoch:
            return True
        self.held += 1
        self._keep(epoch, item)
        return False

    def _keep(self, epoch, item):
        queue = self._held.pop(epoch, [])
        queue.append(item)
        del queue[:-self.per_epoch]
        self._held[epoch] = queue                  # most recently heard last
        while len(self._held) > self.epochs:
            del self._held[next(iter(self._held))]

    def holding(self, epoch: int) -> int:
        """Return how many inputs are held for ``epoch`` (count)."""
        return len(self._held.get(epoch, []))
