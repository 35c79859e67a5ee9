# Copyright 2025 Roofbolter control maintainers
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""The verdict on a run: OK or DEGRADED, from the plant's counters (no ROS import).

:func:`judge` runs a list of checks (:data:`CHECKS`) over the :class:`Facts` of a run; each
check is a pure function ``check(facts) -> reason or None``, so another check (e.g. "the
controller lost tracking") is one more function in the list. The plant's finish line and
``run_scenario`` (exit status 3 when degraded) use it.

Real-time figures: the share of steps integrated without a fresh command (missing), of
commands admitted after their step (late), of commands not applied (stale, per step), the
watchdog closures (timeouts) and the longest run of consecutive steps without a fresh
command (longest gap, s). A run is DEGRADED when the missing share exceeds ``max_missing``
(fraction, default :data:`DEFAULT_MAX_MISSING`). In lockstep no step is integrated without
its command, so a lockstep run is never degraded by the real-time check.
"""

from dataclasses import dataclass
from dataclasses import field
from typing import Any, Callable, Dict, List, Optional, Sequence

DEFAULT_MAX_MISSING = 0.01
"""Share of steps without a fresh command above which a run is DEGRADED (fraction)."""


@dataclass
class Facts:
    """
    What a verdict is drawn from (the plant's counters at the end of the run).

    Attributes
    ----------
    mode : str
        'lockstep' or 'realtime'.
    steps : int
        Steps the plant integrated (count).
    period : float
        Control period h (s).
    missing, late, stale, timeouts : int
        PlantStatus counters: steps without a command answering them (count of steps),
        late and stale commands (count of messages), valve closures (count).
    longest_run : int
        Longest run of consecutive steps without a fresh command (count of steps).
    max_missing : float
        Threshold of the missing share (fraction).
    extra : dict
        Further facts for further checks (name -> value).
    """

    mode: str
    steps: int
    period: float
    missing: int = 0
    late: int = 0
    stale: int = 0
    timeouts: int = 0
    longest_run: int = 0
    max_missing: float = DEFAULT_MAX_MISSING
    extra: Dict[str, Any] = field(default_factory=dict)

    def share(self, count: int) -> float:
        """Return ``count`` per integrated step (fraction; 0 before any step)."""
        return count / self.steps if self.steps > 0 else 0.0

    @property
    def longest_gap(self) -> float:
        """The longest run of steps without a fresh command (s)."""
        return self.longest_run * self.period


def check_missing(facts: Facts) -> Optional[str]:
    """
    Return why a real-time run missed too many commands, or None.

    Parameters
    ----------
    facts : Facts
        The run's facts.

    Returns
    -------
    str or None
        'missing commands 2.310 % of steps > max 1.000 %' when the share of steps without a
        fresh command exceeds ``facts.max_missing``.
    """
    share = facts.share(facts.missing)
    if facts.mode == 'realtime' and share > facts.max_missing:
        return 'missing commands %.3f %% of steps > max %.3f %%' % (
            100 * share, 100 * facts.max_missing)
    return None


CHECKS: List[Callable[[Facts], Optional[str]]] = [check_missing]
"""The checks of every verdict; append a check to extend it."""


@dataclass
class Verdict:
    """
    A run's verdict: ``degraded`` with the ``reasons`` (one line each), and its facts.

    Attributes
    ----------
    degraded : bool
        True when a check gave a reason.
    reasons : list of str
        The checks' reasons.
    facts : Facts
        What it was drawn from.
    """

    degraded: bool
    reasons: List[str]
    facts: Facts

    @property
    def word(self) -> str:
        """'DEGRADED' or 'OK'."""
        return 'DEGRADED' if self.degraded else 'OK'

    def figures(self) -> str:
        """Return the figures in one line (shares in %, longest gap in ms)."""
        f = self.facts
        return ('missing %.3f %%, late %.3f %%, stale %.3f %% of %d steps; timeouts %d; '
                'longest gap %.1f ms (%d steps)'
                % (100 * f.share(f.missing), 100 * f.share(f.late), 100 * f.share(f.stale),
                   f.steps, f.timeouts, 1e3 * f.longest_gap, f.longest_run))

    def summary(self) -> str:
        """Return 'DEGRADED (reasons): figures' or 'OK: figures' (one line)."""
        head = self.word + (' (%s)' % '; '.join(self.reasons) if self.reasons else '')
        return '%s: %s' % (head, self.figures())

    def as_dict(self) -> Dict[str, Any]:
        """Return the verdict as plain data (for the run directory's ``verdict.yaml``)."""
        f = self.facts
        return {'verdict': self.word, 'reasons': list(self.reasons), 'mode': f.mode,
                'steps': f.steps, 'period': f.period, 'max_missing': f.max_missing,
                'missing_commands': f.missing, 'missing_share': f.share(f.missing),
                'late_commands': f.late, 'late_share': f.share(f.late),
                'stale_commands': f.stale, 'stale_share': f.share(f.stale),
                'timeouts': f.timeouts, 'longest_missing_run': f.longest_run,
                'longest_gap': f.longest_gap}


def judge(facts: Facts,
          checks: Optional[Sequence[Callable[[Facts], Optional[str]]]] = None) -> Verdict:
    """
    Run the checks over a run's facts.

    Parameters
    ----------
    facts : Facts
        The run's facts.
    checks : sequence of callables, optional
        Default :data:`CHECKS`.

    Returns
    -------
    Verdict
        DEGRADED with every reason a check gave, else OK.
    """
    reasons = [r for r in (check(facts) for check in (CHECKS if checks is None else checks))
               if r]
    return Verdict(bool(reasons), reasons, facts)
