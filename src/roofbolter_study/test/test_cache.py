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

"""cache.py: rows by (key, engine), strict JSON lines, torn lines skipped and counted."""

import json
import math

from roofbolter_study.cache import RunCache

ROW = {'controller': 'adrc', 'index': 3, 'MAAE': 0.1 + 0.2, 'MEAE': math.inf,
       'diverged': True, 'wall_time': 1e-300}


def test_rows_come_back_bit_for_bit_after_reopening(tmp_path):
    path = tmp_path / 'cache.jsonl'
    cache = RunCache(path)
    assert cache.get('k1', 'scalar') is None
    cache.put('k1', 'scalar', ROW)
    again = RunCache(path)
    assert len(again) == 1 and again.skipped == 0
    row = again.get('k1', 'scalar')
    assert row == ROW and row['MAAE'] == 0.30000000000000004 and row['MEAE'] == math.inf
    for line in path.read_text().splitlines():
        json.loads(line, parse_constant=lambda name: (_ for _ in ()).throw(ValueError(name)))


def test_a_row_is_reused_only_by_the_engine_that_made_it(tmp_path):
    cache = RunCache(tmp_path / 'cache.jsonl')
    cache.put('k1', 'scalar', ROW)
    assert cache.get('k1', 'fast') is None
    assert RunCache(tmp_path / 'cache.jsonl').get('k1', 'fast') is None


def test_a_torn_line_is_skipped_counted_and_does_not_spoil_the_next(tmp_path):
    path = tmp_path / 'cache.jsonl'
    cache = RunCache(path)
    cache.put('k1', 'scalar', ROW)
    with open(path, 'a') as f:
        f.write('{"key": "k2", "engine": "scal')          # a crash in mid-write
    cache = RunCache(path)
    assert cache.skipped == 1 and len(cache) == 1
    cache.put('k3', 'scalar', ROW)
    again = RunCache(path)
    assert again.skipped == 1
    assert again.get('k3', 'scalar') == ROW and again.get('k1', 'scalar') == ROW


def test_garbage_lines_are_skipped(tmp_path):
    path = tmp_path / 'cache.jsonl'
    path.write_text('[1, 2]\n{"key": 1, "engine": "scalar", "row": {}}\nnot json\n\n')
    cache = RunCache(path)
    assert len(cache) == 0 and cache.skipped == 4
