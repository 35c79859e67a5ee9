"""
The controller node's step logic without ROS: one measurement in, at most one answer out.

:class:`Stepper` sits between the messages and a :class:`~roofbolter_control.base.
Controller` core. The node (``controller_node``) only converts messages and calls it; the
in-process loop (``batch``) calls it with the stamps a lockstep plant would send, so both run
this code. Times are integer nanoseconds (the header stamps), dt = stamp difference x 1e-9 s.

Details: docs/modules.md, ``roofbolter_control.stepper``.
"""

import math
from typing import Callable
from typing import Dict
from typing import List
from typing import NamedTuple
from typing import Optional
from typing import Set
from typing import Tuple

from roofbolter_control.base import clamp_setpoint
from roofbolter_control.base import Controller
from roofbolter_control.health import HealthBounds
from roofbolter_control.health import LossOfControlMonitor
from roofbolter_control.health import observer_gain_bound

RESYNC = 3
"""Consecutive plausibly ordered dropped measurements that restart the controller (count)."""

MAX_GAP = 1_000_000_000
"""Largest stamp advance beyond ``step_gap * h`` accepted as a stall, not a jump (ns)."""

PERIOD_RTOL = 1e-9
"""Relative tolerance between the plant's period and the controller's h (dimensionless)."""

_MEASUREMENT_OUTCOMES = ('updates', 'rejected', 'diverged', 'repeats', 'stale', 'jumps',
                         'refused')


class Answer(NamedTuple):
    """What to send for a measurement: the valve current (A) and how it was obtained.

    ``kind``: 'update' (the core ran), 'held' (input rejected or step failed: the last
    current), 'repeat' (the step answered before: send the same command again).
    """

    current: float
    kind: str


class _Seen(NamedTuple):
    epoch: int
    step: int
    stamp: int            # ns


def _silent(level: str, text: str) -> None:
    pass


def _as_float(x):
    try:
        return float(x)
    except (TypeError, ValueError, OverflowError):
        return math.nan


class Stepper:
    """
    Step logic of the controller node around a controller core (no ROS).

    Parameters
    ----------
    controller : Controller
        The core (``make_controller``); its ``h`` parameter is the design period (s).
    speed_max : float
        Upper end of the setpoint range (rad/s), the plant's speed_max.
    log : callable, optional
        ``log(level, text)`` with level 'info', 'warn' or 'error'.

    """

    def __init__(self, controller: Controller, speed_max: float,
                 log: Optional[Callable[[str, str], None]] = None) -> None:
        self.controller = controller
        self.h = float(controller.params['h'])
        self._h_ns = self.h * 1e9
        self.speed_max = float(speed_max)
        self.log = log or _silent
        self.x_d = 0.0
        self.counters = dict.fromkeys(
            ('measurements',) + _MEASUREMENT_OUTCOMES
            + ('restarts', 'setpoints', 'late_setpoints', 'clamped_setpoints',
               'rejected_setpoints', 'lost_control'), 0)
        self.monitor = LossOfControlMonitor(self._bounds())
        self._monitored = controller._params
        # [(step, speed rad/s, accepted count at arrival)]
        self._pending: List[Tuple[int, float, int]] = []
        # _Seen of the last measurement answered in sequence
        self._last: Optional[_Seen] = None
        self._t_update: Optional[int] = None     # stamp of the core's last update (ns)
        # (_Seen, count) of consecutive dropped measurements
        self._candidate: Optional[Tuple[_Seen, int]] = None
        self._accepted = 0        # measurements accepted in sequence, all sessions
        self._status_epoch: Optional[int] = None
        # (epoch, period) of a status with the wrong period
        self._refusing: Optional[Tuple[int, float]] = None
        self._episode: Dict[str, int] = {}   # warning key -> count in this episode (measurements)
        self._sp_episode: Set[str] = set()   # the same for setpoints

    # -- health ----------------------------------------------------------------------------

    def _bounds(self):
        ctrl = self.controller
        return HealthBounds.from_params(ctrl.params, observer_gain_bound(ctrl.observer))

    def _watch(self, dt):
        """Feed the monitor the core's last step (bounds follow a change of the core)."""
        ctrl = self.controller
        if ctrl._params is not self._monitored:
            self._monitored = ctrl._params
            self.monitor.bounds = self._bounds()
        o = ctrl.observer
        if o is None:
            return self.monitor.update(dt, ctrl.x_d1 - ctrl.y, ctrl.saturated)
        return self.monitor.update(dt, ctrl.x_d1 - ctrl.y, ctrl.saturated, o.x2_hat,
                                   o.x3_hat, o.x4_hat, o.gain)

    # -- logging ---------------------------------------------------------------------------

    def _warn(self, key, text, setpoint=False):
        if key not in (self._sp_episode if setpoint else self._episode):
            self.log('warn', text + ' (logged once until normal input resumes; see counters)')
        if setpoint:
            self._sp_episode.add(key)
        else:
            self._episode[key] = self._episode.get(key, 0) + 1

    def _end_episode(self):
        if self._episode:
            self.log('info', 'normal measurements resumed after %s' % ', '.join(
                '%d %s' % (n, k) for k, n in sorted(self._episode.items())))
            self._episode = {}

    # -- plant status ------------------------------------------------------------------------

    def plant_status(self, epoch: int, period: float) -> None:
        """
        Take a plant status: its session ``epoch`` and control ``period`` (s).

        Parameters
        ----------
        epoch : int
            The plant's session epoch.
        period : float
            The plant's control period (s).
        """
        self._status_epoch = epoch
        period = _as_float(period)
        ok = abs(period - self.h) <= PERIOD_RTOL * self.h
        if not ok:
            if self._refusing is None or self._refusing != (epoch, period):
                self.log('error', 'the plant runs with period %r s but this controller is '
                                  'designed for h = %r s: measurements are not answered '
                                  '(restart the controller with -p h:=%r)'
                                  % (period, self.h, period))
            self._refusing = (epoch, period)
        elif self._refusing is not None:
            self.log('info', 'the plant period %r s matches h again: answering' % period)
            self._refusing = None

    @property
    def refusing(self) -> bool:
        """True while the plant's period differs from h (no measurement is answered)."""
        return self._refusing is not None

    # -- setpoints ---------------------------------------------------------------------------

    def setpoint(self, step: int, speed: float, source: str = '') -> None:
        """
        Take a speed set point ``speed`` (rad/s) that applies from ``step`` on (0 = at once).

        Parameters
        ----------
        step : int
            The first step the set point applies at (0: at once).
        speed : float
            The set point (rad/s).
        source : str, optional
            Who sent it (for the log).
        """
        c = self.counters
        c['setpoints'] += 1
        speed = _as_float(speed)
        if not math.isfinite(speed):
            c['rejected_setpoints'] += 1
            self._warn('setpoint_nan', 'setpoint %r is not finite: ignored' % (speed,), True)
            return
        top = self.speed_max
        clamped, outside = clamp_setpoint(speed, 0.0, top)
        if outside:
            c['clamped_setpoints'] += 1
            self._warn('setpoint_range', 'setpoint %.3f rad/s outside the plant range [0, %.3f] '
                       'rad/s: clamped to %.3f' % (speed, top, clamped), True)
            speed = clamped
        else:
            self._sp_episode.clear()
        last_step = self._session_last_step()
        if step == 0:
            self._pending = [p for p in self._pending if p[0] > last_step + 1]
            self.x_d = speed
            self.log('info', 'setpoint x_d = %.3f rad/s from %r (at once)' % (speed, source))
            return
        if step <= last_step:
            c['late_setpoints'] += 1
            self._warn('late_setpoint', 'setpoint for step %d arrived after step %d: applied '
                                        'at the next step' % (step, last_step), True)
        self._pending.append((step, speed, self._accepted))
        self._pending.sort(key=lambda p: p[0])

    def _session_last_step(self):
        last = self._last
        if last is None or (self._status_epoch is not None
                            and self._status_epoch != last.epoch):
            return -1         # no session yet, or a new plant announced itself
        return last.step

    # -- measurements ------------------------------------------------------------------------

    def measurement(self, epoch: int, step: int, stamp: int, speed: float) -> Optional[Answer]:
        """
        Take a measurement; return the :class:`Answer` to send, or None (send nothing).

        ``epoch`` and ``step`` are the message's integers, ``stamp`` its header stamp in ns,
        ``speed`` the measured speed (rad/s).

        Parameters
        ----------
        epoch, step : int
            The message's session epoch and step.
        stamp : int
            The message's header stamp (ns).
        speed : float
            The measured speed (rad/s).
        """
        c = self.counters
        c['measurements'] += 1
        if self._refusing is not None:
            c['refused'] += 1
            self._warn('refused', 'measurement of step %d not answered: plant period %r s '
                                  '!= h = %r s' % (step, self._refusing[1], self.h))
            return None
        last = self._last
        if last is None:
            return self._accept(epoch, step, stamp, speed)
        if epoch != last.epoch:
            self._restart('the plant session changed (epoch %d -> %d)' % (last.epoch, epoch))
            return self._accept(epoch, step, stamp, speed)
        if step == last.step:
            c['repeats'] += 1
            return Answer(self.controller.current, 'repeat')
        if step == 0:
            self._restart('the step went back to 0 after %d (a new plant)' % last.step)
            return self._accept(epoch, step, stamp, speed)
        if step < last.step:
            why = 'stale', 'measurement of step %d after step %d' % (step, last.step)
        else:
            why = self._out_of_sequence(last, step, stamp)
            if why is None:
                return self._accept(epoch, step, stamp, speed)
        return self._drop(why, _Seen(epoch, step, stamp), speed)

    def _out_of_sequence(self, prev, step, stamp):
        """Return None if (step, stamp) plausibly follows ``prev``, else (counter, text)."""
        gap = step - prev.step
        dt = stamp - prev.stamp
        if dt <= 0:
            return 'stale', 'stamp of step %d does not advance (%d ns after step %d)' % (
                step, dt, prev.step)
        if gap * self._h_ns > 2 * dt + 10 * self._h_ns:
            return 'jumps', 'step %d is implausibly far ahead of step %d (%d steps in %.6g s)' % (
                step, prev.step, gap, dt * 1e-9)
        if dt > gap * self._h_ns + MAX_GAP:
            return 'jumps', 'stamp of step %d is %.6g s after step %d (%d steps): implausible' % (
                step, dt * 1e-9, prev.step, gap)
        return None

    def _drop(self, why, seen, speed):
        """Drop an out-of-sequence measurement, or resync on RESYNC consecutive ones."""
        cand = self._candidate
        if (cand is not None and cand[0].epoch == seen.epoch and seen.step > cand[0].step
                and self._out_of_sequence(cand[0], seen.step, seen.stamp) is None):
            count = cand[1] + 1
        else:
            count = 1
        if count >= RESYNC:
            self._restart('%d consecutive measurements out of sequence, the last: %s'
                          % (count, why[1]))
            return self._accept(seen.epoch, seen.step, seen.stamp, speed)
        self._candidate = (seen, count)
        self.counters[why[0]] += 1
        self._warn(why[0], why[1] + ': dropped')
        return None

    def _restart(self, reason):
        self.counters['restarts'] += 1
        self._warn('restart', 'controller reset: ' + reason)
        self.controller.reset()
        self.monitor.reset()
        keep = self._accepted
        self._pending = [p for p in self._pending if p[2] >= keep]
        self._last = None
        self._t_update = None
        self._candidate = None

    def _accept(self, epoch, step, stamp, speed):
        c = self.counters
        self._last = _Seen(epoch, step, stamp)
        self._candidate = None
        self._accepted += 1
        pending = self._pending
        while pending and pending[0][0] <= step:
            self.x_d = pending.pop(0)[1]
        ctrl = self.controller
        dt = self.h if self._t_update is None else (stamp - self._t_update) * 1e-9
        rejected = ctrl.rejected_inputs
        diverged = ctrl.divergences
        held = ctrl.current
        current = ctrl.update(self.x_d, speed, dt)
        if ctrl.divergences != diverged:
            c['diverged'] += 1
            self._t_update = None
            self.monitor.failed('the controller could not complete a step')
            self._warn('diverged', 'the controller could not complete step %d (%s): reset, '
                                   'last command held' % (step, ctrl.divergence))
            return Answer(ctrl.current, 'held')
        if ctrl.rejected_inputs != rejected:
            c['rejected'] += 1
            what = ('not finite' if not math.isfinite(speed) else
                    'beyond the plausibility bound +-%.6g rad/s' % ctrl.measurement_max)
            self._warn('rejected', 'measurement %r rad/s at step %d is %s: last command held'
                       % (speed, step, what))
            return Answer(ctrl.current, 'held')
        verdict = self._watch(dt)
        if verdict.lost:
            ctrl.abandon(held, verdict.reason)
            c['diverged'] += 1
            c['lost_control'] += 1
            self._t_update = None
            if 'lost_control' not in self._episode:
                self.log('error', 'loss of control at step %d: %s: controller reset, last '
                                  'command held (logged once until normal input resumes)'
                         % (step, verdict.reason))
            self._episode['lost_control'] = self._episode.get('lost_control', 0) + 1
            return Answer(ctrl.current, 'held')
        c['updates'] += 1
        self._t_update = stamp
        self._end_episode()
        return Answer(current, 'update')
