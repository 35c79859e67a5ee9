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

"""The loss account: gaps, tail, impossible steps, /clock, and what `recover` keeps."""

import json

from roofbolter_analysis import bag as bagmod
from roofbolter_analysis import bag_repair
from roofbolter_analysis import loss
from roofbolter_analysis import topics as tp
from roofbolter_analysis import writer as writermod
import synth


def _tally(**topics):
    t = loss.Tally()
    for name, typ in topics.items():
        t.track(name, typ)
    return t


def test_gaps_and_the_tail_are_missing_after_finished():
    t = _tally(truth=tp.PLANT_TRUTH_TYPE, state=tp.CONTROLLER_STATE_TYPE)
    for k in (0, 1, 4, 5):
        t.add_step('truth', k)
    t.add_status(tp.STATE_FINISHED, 9, 1e-3)
    # truth: 2, 3 and the tail 6..9; state: nothing of 0..9
    assert t.missing() == {'truth': 6, 'state': 10}
    assert not t.complete()


def test_an_interrupted_run_expects_the_controller_one_step_behind():
    t = _tally(meas=tp.ROTATION_MEASUREMENT_TYPE, cmd=tp.VALVE_COMMAND_TYPE)
    for k in range(11):
        t.add_step('meas', k)
    for k in range(10):
        t.add_step('cmd', k)         # measurement 10 not answered yet: no loss
    assert t.missing() == {'meas': 0, 'cmd': 0}
    assert t.finals() == {'meas': 10, 'cmd': 9}
    assert not t.complete()          # no FINISHED


def test_an_impossible_step_is_unexpected_and_never_inflates_the_missing_count():
    t = _tally(meas=tp.ROTATION_MEASUREMENT_TYPE)
    for step in (0, 1, 2**64 - 1, 2, 2**64 - 1, 3, 3, None):
        t.add_step('meas', step)
    t.add_status(tp.STATE_FINISHED, 3, 1e-3)
    assert t.missing() == {'meas': 0} and t.complete()
    data = t.custom_data()
    assert json.loads(data[loss.UNEXPECTED_KEY]) == {'meas': 3}
    assert json.loads(data[loss.REPEATED_KEY]) == {'meas': 1}
    t2 = _tally(meas=tp.ROTATION_MEASUREMENT_TYPE)
    t2.add_step('meas', 0)
    t2.add_step('meas', 2**64 - 1)
    t2.add_status(tp.STATE_FINISHED, 5, 1e-3)
    assert t2.missing() == {'meas': 5}        # at most final + 1, whatever the steps


def test_clock_steps_come_from_the_stamps_once_the_period_is_known():
    t = _tally(clock=tp.CLOCK_TYPE)
    for k in (0, 1, 2, 4):
        t.add_clock('clock', k * 2_000_000)      # h = 2 ms, before any status
    assert t.missing() == {}                     # unchecked without a period
    t.add_status(tp.STATE_RUNNING, 0, 0.002)
    t.add_clock('clock', 5 * 2_000_000)
    t.add_status(tp.STATE_FINISHED, 6, 0.002)
    assert t.missing() == {'clock': 2}           # steps 3 and 6


def test_the_ledger_counts_across_byte_boundaries():
    led = loss.StepLedger()
    for k in range(0, 100, 3):
        led.add(k)
    for final in (0, 7, 8, 9, 63, 64, 99, 1000):
        expected = len([k for k in range(0, 100, 3) if k <= final])
        assert led.count_upto(final) == expected
        assert led.missing(final) == final + 1 - expected


def test_bag_loss_reads_the_account_back_without_counting_a_loss_twice():
    account = loss.bag_loss({
        loss.MISSING_KEY: json.dumps({tp.PLANT_TRUTH: 23, tp.CLOCK: 0}),
        loss.LOST_KEY: json.dumps({tp.PLANT_TRUTH: 23, tp.PLANT_STATUS: 1}),
        loss.FINAL_KEY: '10000', loss.FINISHED_KEY: 'true'})
    assert account['total'] == 24 and account['final'] == 10000 and account['finished']
    assert loss.describe(account) == (f'24 steps missing ({tp.PLANT_TRUTH}: 23, '
                                      f'{tp.PLANT_STATUS}: 1 messages lost); the middleware '
                                      'reported 23 of them lost')
    foreign = loss.bag_loss({})
    assert foreign['total'] == 0 and not foreign['accounted']
    garbage = loss.bag_loss({loss.MISSING_KEY: '[1, 2', loss.FINAL_KEY: 'x'})
    assert garbage['total'] == 0 and garbage['final'] is None


def _gapped_bag(path, steps, custom=None):
    s = synth.store(tp.PLANT_TRUTH_TYPE, tp.CONTROLLER_STATE_TYPE)
    with writermod.BagWriter(path) as w:
        ht = w.add_topic(tp.PLANT_TRUTH, tp.PLANT_TRUTH_TYPE)
        hc = w.add_topic(tp.CONTROLLER_STATE, tp.CONTROLLER_STATE_TYPE)
        for k in steps:
            ns = k * 1_000_000
            w.write(ht, ns, synth.plant_truth(s, k, ns))
            w.write(hc, ns, synth.controller_state(s, k, ns))
        for key, value in (custom or {}).items():
            w.set_custom_data(key, value)
    return path


def test_recover_recounts_the_loss_of_a_bag_without_metadata(tmp_path):
    bag = _gapped_bag(tmp_path / 'b', [0, 1, 2, 5, 6])
    (bag / 'metadata.yaml').unlink()       # what a hard kill leaves
    report = bag_repair.recover_bag(bag)
    assert report.metadata_rebuilt
    custom = bagmod.bag_info(bag).custom_data
    # no FINISHED: truth (the plant's) should hold 0..6, the state 0..5; 3, 4 are missing
    assert json.loads(custom[loss.MISSING_KEY]) == {tp.PLANT_TRUTH: 2,
                                                    tp.CONTROLLER_STATE: 2}
    assert json.loads(custom[loss.UNEXPECTED_KEY]) == {tp.CONTROLLER_STATE: 1}
    assert custom['recovered'] == 'true'
    assert loss.bag_loss(custom)['total'] == 4


def test_recover_keeps_the_recorders_counters(tmp_path):
    custom = loss.Tally().custom_data({tp.PLANT_TRUTH: 4})
    custom[loss.MISSING_KEY] = json.dumps({tp.PLANT_TRUTH: 7})
    bag = _gapped_bag(tmp_path / 'b', range(10), custom)
    meta = bag / 'metadata.yaml'
    meta.write_text(meta.read_text().replace('message_count: 20', 'message_count: 21', 1))
    bag_repair.recover_bag(bag)               # metadata.yaml lied: rebuilt, counters kept
    account = loss.bag_loss(bagmod.bag_info(bag).custom_data)
    assert account['missing'][tp.PLANT_TRUTH] == 7 and account['lost'] == {tp.PLANT_TRUTH: 4}


def test_a_real_time_run_has_no_clock_to_account():
    t = _tally(meas=tp.ROTATION_MEASUREMENT_TYPE, clock=tp.CLOCK_TYPE)
    t.add_status(tp.STATE_RUNNING, 0, 0.002, 'realtime')
    for k in range(3):
        t.add_step('meas', k)
    t.add_status(tp.STATE_FINISHED, 2, 0.002, 'realtime')
    assert t.missing() == {'meas': 0} and t.complete()
