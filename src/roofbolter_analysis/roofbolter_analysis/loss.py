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

"""Which steps of a run a recording holds and how many it misses (pure Python, no rclpy).

One definition of "loss" (the steps 0..final of each per-step topic a recording lacks),
used alike by the recorder while it records, by `recover`, `score` and `run_scenario`.

Details: docs/modules.md, ``roofbolter_analysis.loss``.
"""

from array import array
import json
from pathlib import Path
from typing import Any
from typing import Dict
from typing import List
from typing import Mapping
from typing import Optional
from typing import Union

from roofbolter_ros import names

STEP_LIMIT = 1 << 26
"""Steps tracked per topic (count): 67 million, 37 h at h = 2 ms; a bitmap of 8 MiB at most."""

PLANT = 'plant'
ANSWER = 'answer'

#: The per-step message types and who publishes them: the plant, or the controller answering.
STEP_KINDS = {
    names.ROTATION_MEASUREMENT_TYPE: PLANT,
    names.PLANT_TRUTH_TYPE: PLANT,
    names.CLOCK_TYPE: PLANT,
    names.VALVE_COMMAND_TYPE: ANSWER,
    names.CONTROLLER_STATE_TYPE: ANSWER,
}

MISSING_KEY = 'recorder_missing_steps'
LOST_KEY = 'recorder_lost_messages'
FINAL_KEY = 'recorder_final_step'
FINISHED_KEY = 'recorder_finished'
UNEXPECTED_KEY = 'recorder_unexpected_steps'
REPEATED_KEY = 'recorder_repeated_steps'
WRITE_ERROR_KEY = 'recorder_write_error'
RANGES_KEY = 'recorder_missing_ranges'
INCOMPLETE_KEY = 'recorder_incomplete'
MAX_RANGES = 100
"""Missing step ranges stored per topic (count); more are merged into the last one."""


class StepLedger:
    """The distinct steps received on one topic: a bitmap over 0 .. `STEP_LIMIT` - 1."""

    __slots__ = ('_bits', 'received', 'repeated', 'out_of_range', 'last')

    def __init__(self) -> None:
        self._bits = bytearray()
        self.received = 0
        self.repeated = 0
        self.out_of_range = 0
        self.last: Optional[int] = None

    def add(self, step: Optional[int]) -> None:
        """Record one message of step ``step`` (int, or None when it could not be read)."""
        if step is None or step < 0 or step >= STEP_LIMIT:
            self.out_of_range += 1
            return
        byte = step >> 3
        mask = 1 << (step & 7)
        bits = self._bits
        if byte >= len(bits):
            bits.extend(bytes(max(byte + 1, 2 * len(bits), 64) - len(bits)))
        if bits[byte] & mask:
            self.repeated += 1
            return
        bits[byte] |= mask
        self.received += 1
        if self.last is None or step > self.last:
            self.last = step

    def count_upto(self, final: Optional[int]) -> int:
        """Return how many distinct steps in 0..final were received."""
        if final is None or final < 0:
            return 0
        n = final + 1
        full = min(n >> 3, len(self._bits))
        count = int.from_bytes(self._bits[:full], 'little').bit_count()
        rest = n & 7
        if rest and (n >> 3) < len(self._bits):
            count += (self._bits[n >> 3] & ((1 << rest) - 1)).bit_count()
        return count

    def missing(self, final: Optional[int]) -> int:
        """Return the steps of 0..final never received (0 when final is None or < 0)."""
        if final is None or final < 0:
            return 0
        return final + 1 - self.count_upto(final)

    def missing_ranges(self, final: Optional[int],
                       limit: int = MAX_RANGES) -> List[List[int]]:
        """Return the steps of 0..final never received as ``[first, last]`` ranges.

        At most `limit` ranges: the last one then spans everything from its first step to
        `final` (its steps are not all missing; the count of `missing` is exact).

        Parameters
        ----------
        final : int or None
            The last step expected (None: none).
        limit : int, optional
            The most ranges returned.
        """
        if final is None or final < 0:
            return []
        out: List[List[int]] = []
        bits = self._bits
        start: Optional[int] = None      # first step of the open range
        step = 0
        while step <= final:
            byte = step >> 3
            value = bits[byte] if byte < len(bits) else 0
            if step & 7 == 0 and value in (0, 0xFF) and step + 7 <= final:
                have = value == 0xFF       # eight steps at once
                width = 8
            else:
                have = bool(value & (1 << (step & 7)))
                width = 1
            if byte >= len(bits):          # nothing received from here on
                have, width = False, final + 1 - step
            if have and start is not None:
                out.append([start, step - 1])
                start = None
            elif not have and start is None:
                start = step
            step += width
        if start is not None:
            out.append([start, final])
        if len(out) > limit:
            out[limit - 1:] = [[out[limit - 1][0], final]]
        return out

    def unexpected(self, final: Optional[int]) -> int:
        """Return the messages whose step is above final or is no step at all."""
        beyond = self.received - self.count_upto(final) if final is not None else 0
        return self.out_of_range + beyond


class Tally:
    """The loss account of one recording: a `StepLedger` per per-step topic, the final step.

    Feed it with `track` (once per topic), `add_step` / `add_clock` (per message) and
    `add_status` (per PlantStatus); read `missing`, `complete` and `custom_data`.
    """

    def __init__(self) -> None:
        self.ledgers: Dict[str, StepLedger] = {}
        self.kinds: Dict[str, str] = {}
        self.finished_step: Optional[int] = None
        self.period: Optional[float] = None
        self.floor: Optional[int] = None
        self._clock_pending: Dict[str, 'array[int]'] = {}

    def track(self, topic: str, msgtype: str) -> bool:
        """
        Start accounting ``topic`` if ``msgtype`` is a per-step type; return whether.

        Parameters
        ----------
        topic, msgtype : str
            The topic and its type.
        """
        kind = STEP_KINDS.get(msgtype)
        if kind is None:
            return False
        if topic not in self.ledgers:
            self.ledgers[topic] = StepLedger()
            self.kinds[topic] = kind
            if msgtype == names.CLOCK_TYPE:
                self._clock_pending[topic] = array('q')
        return True

    def add_step(self, topic: str, step: Optional[int]) -> None:
        """
        One message of a per-step topic with its `step` field.

        Parameters
        ----------
        topic : str
            The topic.
        step : int or None
            The message's step.
        """
        self.ledgers[topic].add(step)

    def add_clock(self, topic: str, stamp_ns: int) -> None:
        """
        One /clock message (its stamp, ns): step = stamp / period once the period is known.

        Parameters
        ----------
        topic : str
            The topic (/clock).
        stamp_ns : int
            The clock's stamp (ns).
        """
        if topic not in self.ledgers:
            return
        if self.period is None:
            self._clock_pending[topic].append(stamp_ns)
            return
        self.ledgers[topic].add(self._clock_step(stamp_ns))

    def _clock_step(self, stamp_ns: int) -> int:
        period: Any = self.period   # known when this is called
        return int(round(stamp_ns / (period * 1e9)))

    def add_status(self, state: int, step: int, period: float, mode: str = '') -> None:
        """
        One PlantStatus: its state, step, period (s) and mode ('realtime': no /clock).

        Parameters
        ----------
        state, step : int
            The status's state and step.
        period : float
            The control period (s).
        mode : str, optional
            The plant's mode.
        """
        if mode == 'realtime':
            for topic in self._clock_pending:
                self.ledgers.pop(topic, None)
                self.kinds.pop(topic, None)
            self._clock_pending.clear()
        if self.period is None and period > 0 and period == period:
            self.period = float(period)
            for topic, pending in self._clock_pending.items():
                for stamp in pending:
                    self.ledgers[topic].add(self._clock_step(stamp))
                del pending[:]
        if state == names.STATE_FINISHED:
            self.finished_step = int(step)

    def assume(self, final: Optional[int], finished: bool) -> None:
        """Expect at least the steps 0..final of an earlier account of the same run.

        What a recount from a bag's messages uses (`recover`, the recorder after a write
        error): the run reached `final` (the plant's step; FINISHED at it when `finished`)
        even when the messages of its last steps are not in the bag.

        Parameters
        ----------
        final : int or None
            The earlier account's final step.
        finished : bool
            Whether the run was FINISHED at it.
        """
        if final is None or final < 0:
            return
        if finished:
            if self.finished_step is None or self.finished_step < final:
                self.finished_step = int(final)
        elif self.floor is None or final > self.floor:
            self.floor = int(final)

    def finals(self) -> Dict[str, Optional[int]]:
        """Return topic -> the last step it should hold (None: nothing expected yet)."""
        if self.finished_step is not None:
            return dict.fromkeys(self.ledgers, self.finished_step)
        seen = [led.last for topic, led in self.ledgers.items()
                if self.kinds[topic] == PLANT and led.last is not None]
        if self.floor is not None:
            seen.append(self.floor)
        top = max(seen) if seen else None
        out: Dict[str, Optional[int]] = {}
        for topic in self.ledgers:
            if top is None:
                out[topic] = None
            else:
                out[topic] = top if self.kinds[topic] == PLANT else top - 1
        return out

    def missing(self) -> Dict[str, int]:
        """Return the steps missing per topic (gaps and tail; no clock check without period)."""
        finals = self.finals()
        out = {}
        for topic, led in self.ledgers.items():
            if topic in self._clock_pending and self.period is None:
                continue
            out[topic] = led.missing(finals[topic])
        return out

    def total_missing(self) -> int:
        """Return the steps missing on all topics together (count)."""
        return sum(self.missing().values())

    def missing_ranges(self) -> Dict[str, List[List[int]]]:
        """Return topic -> the missing steps as ``[first, last]`` ranges (topics with gaps)."""
        finals = self.finals()
        out = {}
        for topic, led in self.ledgers.items():
            if topic in self._clock_pending and self.period is None:
                continue
            ranges = led.missing_ranges(finals[topic])
            if ranges:
                out[topic] = ranges
        return out

    def complete(self) -> bool:
        """Tell whether FINISHED was seen and every tracked topic holds every step."""
        if self.finished_step is None or not self.ledgers:
            return False
        return self.total_missing() == 0 and len(self.missing()) == len(self.ledgers)

    def custom_data(self, lost: Optional[Mapping[str, int]] = None,
                    write_error: Optional[str] = None) -> Dict[str, str]:
        """
        Return the metadata.yaml custom_data entries (str -> str) of this account.

        Parameters
        ----------
        lost : mapping of str to int, optional
            Messages lost on their way to the bag, by topic.
        write_error : str, optional
            The write error, if any.
        """
        finals = self.finals()
        top = max((f for f in finals.values() if f is not None), default=None)
        data = {
            MISSING_KEY: json.dumps(self.missing()),
            LOST_KEY: json.dumps(dict(lost or {})),
            FINAL_KEY: '' if top is None else str(top),
            FINISHED_KEY: 'true' if self.finished_step is not None else 'false',
            UNEXPECTED_KEY: json.dumps({t: n for t, led in self.ledgers.items()
                                        if (n := led.unexpected(finals[t]))}),
            REPEATED_KEY: json.dumps({t: led.repeated for t, led in self.ledgers.items()
                                      if led.repeated}),
            RANGES_KEY: json.dumps(self.missing_ranges()),
        }
        if write_error:
            data[WRITE_ERROR_KEY] = str(write_error)
            data[INCOMPLETE_KEY] = 'true'
        return data


def _json_mapping(text):
    """Return the JSON object ``text`` holds, or {} for nothing, bad JSON or a non-object."""
    try:
        value = json.loads(text) if text else {}
    except (TypeError, ValueError):
        return {}
    return value if isinstance(value, dict) else {}


def _json_counts(text):
    out = {}
    for key, count in _json_mapping(text).items():
        if isinstance(count, int) and not isinstance(count, bool) and count >= 0:
            out[str(key)] = count
    return out


def _json_ranges(text):
    out = {}
    for key, ranges in _json_mapping(text).items():
        if isinstance(ranges, list) and all(
                isinstance(r, list) and len(r) == 2 and all(
                    isinstance(v, int) and not isinstance(v, bool) for v in r)
                for r in ranges):
            out[str(key)] = ranges
    return out


def format_ranges(ranges: List[List[int]], limit: int = 5) -> str:
    """
    Return '10-20, 30, 40-50' for ``[[10, 20], [30, 30], [40, 50]]`` (at most `limit`).

    Parameters
    ----------
    ranges : list of [int, int]
        The ``[first, last]`` ranges.
    limit : int, optional
        The most ranges shown.
    """
    parts = [f'{a}' if a == b else f'{a}-{b}' for a, b in ranges[:limit]]
    if len(ranges) > limit:
        parts.append(f'... ({len(ranges) - limit} more ranges)')
    return ', '.join(parts)


def bag_loss(custom_data: Optional[Mapping[str, str]]) -> Dict[str, Any]:
    """Read a bag's loss account from its custom_data (dict str -> str).

    Returns a dict: ``missing`` (topic -> steps), ``lost`` (topic -> messages the middleware
    reported lost), ``total`` (the steps missing, plus the messages lost on topics that are
    not per-step ones: a lost truth message is one missing truth step, not two),
    ``final`` (int or None), ``finished`` (bool),
    ``accounted`` (whether the bag has a loss account at all; a foreign bag has none),
    ``write_error`` (str or ''), ``ranges`` (topic -> missing ``[first, last]`` step
    ranges) and ``incomplete`` (True when steps are missing or the recording stopped on a
    write error).
    """
    custom = custom_data or {}
    missing = _json_counts(custom.get(MISSING_KEY))
    lost = _json_counts(custom.get(LOST_KEY))
    try:
        final = int(custom.get(FINAL_KEY, ''))
    except ValueError:
        final = None
    other = sum(n for t, n in lost.items() if t not in missing)
    return {'missing': missing, 'lost': lost,
            'total': sum(missing.values()) + other,
            'final': final, 'finished': custom.get(FINISHED_KEY) == 'true',
            'accounted': MISSING_KEY in custom,
            'write_error': custom.get(WRITE_ERROR_KEY, ''),
            'ranges': _json_ranges(custom.get(RANGES_KEY)),
            'incomplete': bool(sum(missing.values()) + other) or bool(
                custom.get(WRITE_ERROR_KEY)) or custom.get(INCOMPLETE_KEY) == 'true'}


def describe(loss: Mapping[str, Any]) -> str:
    """Return one phrase for a lossy account: '48 steps missing (/roofbolter/...: 48)'."""
    ranges = loss.get('ranges', {})
    parts = [f'{t}: {n}' + (f' [steps {format_ranges(ranges[t])}]' if ranges.get(t) else '')
             for t, n in sorted(loss['missing'].items()) if n]
    parts += [f'{t}: {n} messages lost' for t, n in sorted(loss['lost'].items())
              if n and t not in loss['missing']]
    text = f'{loss["total"]} steps missing ({", ".join(parts)})'
    reported = sum(n for t, n in loss['lost'].items() if t in loss['missing'])
    if reported:
        text += f'; the middleware reported {reported} of them lost'
    if loss.get('write_error'):
        text += f'; recording stopped: {loss["write_error"]}'
    return text


def tally_bag(path: Union[str, Path]) -> Tally:
    """Recount a bag's loss from its messages (what `recover` stores); return a `Tally`."""
    from . import bag as bagmod
    info = bagmod.bag_info(path)
    tally = Tally()
    wanted = []
    for name, t in info.topics.items():
        if tally.track(name, t.msgtype) or t.msgtype == names.PLANT_STATUS_TYPE:
            wanted.append(name)
    if not wanted:
        return tally
    status = [n for n in wanted if info.topics[n].msgtype == names.PLANT_STATUS_TYPE]
    for _, _, _, msg in bagmod.read_bag(path, topics=status):
        tally.add_status(msg.state, msg.step, msg.period, msg.mode)
    steps = [n for n in wanted if n not in status]
    for topic, msgtype, _, msg in bagmod.read_bag(path, topics=steps):
        if msgtype == names.CLOCK_TYPE:
            tally.add_clock(topic, msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)
        else:
            tally.add_step(topic, msg.step)
    return tally
