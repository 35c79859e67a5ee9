"""
What the plant does with each valve command and each step: admission, watchdog, counters (no ROS).

:class:`CommandGate` decides, for one plant session, which valve commands are applied
(lockstep: the one answering the current step; real time: recent ones, with a watchdog).
Times are control steps, never wall time, so every rule is exact and tested without ROS.

Details: docs/modules.md, ``roofbolter_plant.admission``.
"""

import dataclasses
from typing import Any
from typing import List
from typing import Optional
from typing import Tuple

from roofbolter_plant.session import PlantSession
from roofbolter_plant.session import SAFE_CURRENT


@dataclasses.dataclass
class Counters:
    """Command and step counters of a plant session (counts), as in PlantStatus."""

    late: int = 0
    missing: int = 0
    rejected: int = 0
    saturated: int = 0
    stale: int = 0
    timeouts: int = 0


@dataclasses.dataclass(frozen=True)
class Notice:
    """
    Something to log: ``kind`` ('stale', 'rejected', 'timeout', 'resumed') at ``step`` k.

    ``count`` is, for 'resumed', the number of closures of the episode that ended; else 1.
    ``value`` is the offending current (A) of a 'rejected' notice, the command's step of a
    'stale' one.
    """

    kind: str
    step: int
    count: int = 1
    value: object = None


@dataclasses.dataclass(frozen=True)
class Verdict:
    """What :meth:`CommandGate.receive` made of a command: ``status`` and ``current`` (A)."""

    status: str             # 'stale' or the validation status: 'ok', 'saturated', 'rejected'
    current: float          # the current to apply (A): validated, SAFE_CURRENT if rejected
    late: bool = False      # real time: admitted, but for a step before k

    @property
    def admitted(self) -> bool:
        """True unless the command is stale."""
        return self.status != 'stale'


class _Episode:
    """Once-per-episode bookkeeping of one kind of event."""

    def __init__(self, quiet_steps):
        self.quiet_steps = quiet_steps
        self.active = False
        self.count = 0
        self._quiet = 0

    def occur(self) -> bool:
        """Record one occurrence; return True if it starts a new episode."""
        self._quiet = 0
        self.count += 1
        if self.active:
            return False
        self.active = True
        self.count = 1
        return True

    def step_without(self) -> Optional[int]:
        """Record a step without an occurrence; return the episode's count if this ends it."""
        if not self.active:
            return None
        self._quiet += 1
        if self._quiet < self.quiet_steps:
            return None
        self.active = False
        return self.count


class CommandGate:
    """
    Admission, watchdog and counters of one plant session; see the module docstring.

    Parameters
    ----------
    session : PlantSession
        The session whose step ``k`` commands must answer (the gate never steps it).
    epoch : int
        Plant session id (dimensionless): commands of another epoch are stale.
    lockstep : bool
        Lockstep rules if True, real-time rules otherwise.
    timeout_periods : int
        N (count, >= 1): real-time admission window and watchdog time-out, in steps.
    quiet_steps : int
        Steps without an occurrence that end an episode (count, >= 1).
    """

    def __init__(self, session: PlantSession, epoch: int, lockstep: bool,
                 timeout_periods: int, quiet_steps: int) -> None:
        if int(timeout_periods) < 1 or int(quiet_steps) < 1:
            raise ValueError('timeout_periods and quiet_steps must be >= 1 (count), got %r, %r'
                             % (timeout_periods, quiet_steps))
        self.session = session
        self.epoch = int(epoch)
        self.lockstep = bool(lockstep)
        self.timeout_periods = int(timeout_periods)
        self.quiet_steps = int(quiet_steps)
        self.counters = Counters()
        self.valve_closed = False
        # (step, current A, validation status) of the last admitted
        self._held: Optional[Tuple[int, float, str]] = None
        self._last_good: Optional[int] = None      # step of the last admitted finite command
        self._episodes = {kind: _Episode(int(quiet_steps))
                          for kind in ('stale', 'rejected', 'timeout')}
        self._notices: List[Notice] = []

    def set_timeout_periods(self, periods: int) -> None:
        """Change N (count, >= 1) from the next command or step on."""
        if int(periods) < 1:
            raise ValueError('timeout_periods must be >= 1 (count), got %r' % (periods,))
        self.timeout_periods = int(periods)

    def notices(self) -> List[Notice]:
        """Return and forget the notices since the last call."""
        out, self._notices = self._notices, []
        return out

    # -- commands --------------------------------------------------------------------------

    def receive(self, epoch: int, step: int, current: float) -> Verdict:
        """
        Admit or refuse one command answering ``step`` of ``epoch`` with ``current`` (A).

        Lockstep: an admitted command is to be applied to step k now (the caller steps the
        session).  Real time: it is held for the next :meth:`tick`.

        Parameters
        ----------
        epoch, step : int
            The command's session epoch and the step it answers.
        current : float
            The command (A).
        """
        k = self.session.k
        if self.lockstep:
            fresh = epoch == self.epoch and step == k
        else:
            held_step = None if self._held is None else self._held[0]
            fresh = (epoch == self.epoch and k - self.timeout_periods < step <= k
                     and (held_step is None or step >= held_step))
        if not fresh:
            self.counters.stale += 1
            if self._episodes['stale'].occur():
                self._notices.append(Notice('stale', k, value=step))
            return Verdict('stale', SAFE_CURRENT)
        value, status = self.session.validate(current)
        if status == 'rejected':
            self.counters.rejected += 1
            if self._episodes['rejected'].occur():
                self._notices.append(Notice('rejected', k, value=current))
        elif status == 'saturated':
            self.counters.saturated += 1
        late = not self.lockstep and step < k
        if late:
            self.counters.late += 1
        if not self.lockstep:
            self._held = (step, value, status)
            if status != 'rejected':
                self._last_good = step
        return Verdict(status, value, late)

    # -- steps -----------------------------------------------------------------------------

    def tick(self) -> float:
        """
        Real time: return the current (A) to integrate step k with, and count the step.

        Call once per step, before the session integrates it.
        """
        if self.lockstep:
            raise RuntimeError('CommandGate.tick: real-time mode only')
        k = self.session.k
        n = self.timeout_periods
        held: Any = self._held   # set whenever _last_good is
        if held is None or held[0] != k:
            self.counters.missing += 1
        if self._last_good is None or k - self._last_good >= n:
            current = SAFE_CURRENT
            if not self.valve_closed and (self._last_good is not None or k >= n):
                self.valve_closed = True
                self.counters.timeouts += 1
                if self._episodes['timeout'].occur():
                    self._notices.append(Notice('timeout', k))
        elif held[2] == 'rejected':
            current = SAFE_CURRENT          # the latest command was NaN/inf
        else:
            current = held[1]
            self.valve_closed = False
        self._end_step(k)
        return current

    def stepped(self) -> None:
        """Lockstep: count the step just integrated for the episodes (call after each step)."""
        self._end_step(self.session.k)

    def _end_step(self, k):
        for kind, episode in self._episodes.items():
            busy = kind == 'timeout' and self.valve_closed
            count = None if busy else episode.step_without()
            if count is not None and kind == 'timeout':
                self._notices.append(Notice('resumed', k, count=count))
