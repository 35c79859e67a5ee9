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

"""Tests of roofbolter_analysis.paper_tables: the printed data and the rank agreement."""

import math

import pytest
from roofbolter_analysis import paper_tables as pt
from roofbolter_control.registry import PAPER_LABELS


def test_the_tables_hold_the_printed_rows_of_sections_4_1_and_4_2():
    assert sorted(pt.TABLES) == [2, 3, 4, 5]
    assert list(pt.TABLES[2]['rows']) == ['smc_ineso_lss', 'smc_ineso_prl', 'smc_ineso_leso',
                                          'smc_ineso_neso', 'smc_ineso_no_al', 'smc_ineso']
    assert list(pt.TABLES[4]['rows']) == ['asmc', 'adrc', 'pd_ileso', 'smc_ineso']
    for number, spec in pt.TABLES.items():
        assert list(pt.TABLES[number + 1 if number % 2 == 0 else number - 1]['rows']) == \
            list(spec['rows'])
        for name, (label, values) in spec['rows'].items():
            assert label == PAPER_LABELS[name]
            assert len(values) == 4 and all(v > 0 for v in values)
    assert pt.TABLES[2]['indices'] == ('MAAE', 'MEAE', 'SDAE', 'ITAE')
    assert pt.TABLES[5]['indices'] == ('MAACI', 'MEACI', 'SDACI', 'ITACI')


def test_printed_values_are_kept_digit_for_digit_with_the_paper_inconsistency():
    assert pt.printed(2, 'smc_ineso', 'MEAE') == 0.1758
    assert pt.printed(4, 'smc_ineso', 'MEAE') == 0.1785       # the same run, printed again
    assert pt.printed(2, 'smc_ineso', 'MAAE') == pt.printed(4, 'smc_ineso', 'MAAE') == 2.6771
    assert pt.printed(3, 'smc_ineso_no_al', 'MAACI') == 10.2945
    assert pt.printed(4, 'pd_ileso', 'ITAE') == 21.1758
    assert pt.printed(5, 'adrc', 'MEACI') == 5.3890
    assert pt.printed(5, 'asmc', 'MAACI') < pt.printed(5, 'smc_ineso', 'MAACI')
    assert any('0.1758' in text and '0.1785' in text for text in pt.INCONSISTENCIES)
    with pytest.raises(KeyError):
        pt.printed(4, 'smc_ineso_lss', 'MAAE')


def test_ranks_share_the_best_rank_on_ties():
    assert pt.ranks([3.0, 1.0, 2.0]) == [3, 1, 2]
    assert pt.ranks([1.0, 1.0, 2.0]) == [1, 1, 3]


def test_kendall_tau_b_on_known_orders():
    assert pt.kendall_tau_b([1, 2, 3, 4], [10, 20, 30, 40]) == 1.0
    assert pt.kendall_tau_b([1, 2, 3, 4], [4, 3, 2, 1]) == -1.0
    # one swapped pair of six: (5 - 1) / 6
    assert pt.kendall_tau_b([1, 2, 3, 4], [1, 3, 2, 4]) == pytest.approx(4.0 / 6.0, rel=1e-15)
    # a tie in y: 5 concordant, 0 discordant, 1 tied pair in y: 5 / sqrt(6 * 5)
    assert pt.kendall_tau_b([1, 2, 3, 4], [1, 2, 2, 4]) == pytest.approx(5.0 / math.sqrt(30.0),
                                                                         rel=1e-15)
    assert math.isnan(pt.kendall_tau_b([1, 1, 1], [1, 2, 3]))
    with pytest.raises(ValueError):
        pt.kendall_tau_b([1, 2], [1])


def _measured_from_printed(table):
    spec = pt.TABLES[table]
    return {name: dict(zip(spec['indices'], values))
            for name, (_, values) in spec['rows'].items()}


def test_the_printed_table_agrees_with_itself():
    agree = pt.agreement(4, _measured_from_printed(4))
    for index in ('MAAE', 'MEAE', 'SDAE', 'ITAE'):
        assert agree[index]['tau'] == 1.0 and agree[index]['same_best']
        assert agree[index]['smc_ineso_rank'] == (1, 1)
        assert agree[index]['printed_best'] == ['SMC-INESO']


def test_a_measured_table_that_reverses_one_index_is_scored_so():
    measured = _measured_from_printed(5)
    # reverse MAACI: the printed order ASMC < SMC-INESO < PD-ILESO < ADRC becomes the opposite
    for name, value in (('asmc', 4.0), ('smc_ineso', 3.0), ('pd_ileso', 2.0), ('adrc', 1.0)):
        measured[name]['MAACI'] = value
    agree = pt.agreement(5, measured)
    assert agree['MAACI']['tau'] == -1.0
    assert not agree['MAACI']['same_best'] and agree['MAACI']['best'] == ['ADRC']
    assert agree['MAACI']['printed_best'] == ['ASMC']
    assert agree['MAACI']['smc_ineso_rank'] == (3, 2)
    assert agree['MEACI']['tau'] == 1.0


def test_comparison_markdown_puts_ours_beside_the_paper_with_ranks():
    measured = _measured_from_printed(4)
    measured['smc_ineso']['MEAE'] = 2.0          # now the worst of four
    text = pt.comparison_markdown(4, measured)
    lines = text.splitlines()
    assert lines[0] == ('| Control method | MAAE ours | MAAE paper | MEAE ours | MEAE paper '
                        '| SDAE ours | SDAE paper | ITAE ours | ITAE paper |')
    assert '| SMC-INESO | 2.6771 (1) | 2.6771 (1) | 2.0000 (4) | 0.1785 (1) |' in text
    assert '| *same best* | yes |  | no (ASMC) |' in text
    assert '| *SMC-INESO rank* | 1 of 4 / 1 of 4 |  | 4 of 4 / 1 of 4 |' in text


def test_the_report_leaves_out_tables_without_all_their_runs():
    measured = _measured_from_printed(4)
    measured.update({n: dict(measured['smc_ineso'], MAACI=1.0, MEACI=1.0, SDACI=1.0,
                             ITACI=1.0) for n in ('asmc', 'adrc', 'pd_ileso', 'smc_ineso')})
    text = pt.report_markdown(measured, 'paper')
    assert "# Tables 2-5: measured beside the paper (scenario 'paper')" in text
    assert '## Table 4 (Section 4.2)' in text and '## Table 5 (Section 4.2)' in text
    assert '## Table 2' not in text
    assert 'Left out: Table 2 (no run of smc_ineso_lss, smc_ineso_prl' in text
    assert "## The paper's own inconsistencies" in text
