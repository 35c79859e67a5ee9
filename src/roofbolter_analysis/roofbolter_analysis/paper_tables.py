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

"""
The paper's printed Tables 2-5 as data, and how a measured table agrees with them.

:data:`TABLES` holds every printed number with its table and row (Section 4 of
``shared/paper/smc-ineso-roofbolter.md``, copied digit for digit; the units are the paper's:
e in its speed unit, u in its input unit).  :data:`INCONSISTENCIES` lists what the paper itself
gets wrong or leaves unexplained.  :func:`comparison_markdown` puts a measured table beside the
printed one, with the rank agreement per index:

* **Kendall tau-b** between the measured and the printed values of one index over the
  methods of the table (1: the same order, -1: the reverse, 0: unrelated; ties counted as
  tau-b does); with 4 or 6 methods one swapped pair moves tau by 0.33 or 0.13;
* **same best**: whether the method with the smallest measured value is the one with the
  smallest printed value (a tie counts when the printed best is among the measured best);
* **SMC-INESO rank**: its rank among the methods of the table, measured and printed.
"""

import math
from typing import Any, Dict, List, Mapping, Sequence, Tuple, TypedDict

from roofbolter_study.indices import ERROR_INDICES
from roofbolter_study.indices import INPUT_INDICES


class TableSpec(TypedDict):
    """One printed table: its section, title, columns and rows."""

    section: str
    indices: Tuple[str, ...]
    title: str
    rows: Dict[str, Tuple[str, Tuple[float, ...]]]


#: Measured values: controller name -> index name -> value (the paper's units).
Measured = Mapping[str, Mapping[str, float]]

TABLES: Dict[int, TableSpec] = {
    2: {'section': '4.1', 'indices': ERROR_INDICES,
        'title': 'Performance index of six control methods in terms of e',
        'rows': {
            'smc_ineso_lss': ('SMC-INESO-LSS', (3.2923, 0.2468, 0.3730, 6.3619)),
            'smc_ineso_prl': ('SMC-INESO-PRL', (3.2823, 0.2316, 0.3738, 6.3721)),
            'smc_ineso_leso': ('SMC-INESO-LESO', (3.7320, 0.3616, 0.4122, 8.2216)),
            'smc_ineso_neso': ('SMC-INESO-NESO', (3.7830, 0.4108, 0.4106, 8.4301)),
            'smc_ineso_no_al': ('SMC-INESO/AL', (4.3125, 0.4695, 0.4693, 9.6343)),
            'smc_ineso': ('SMC-INESO', (2.6771, 0.1758, 0.3101, 5.5562)),
        }},
    3: {'section': '4.1', 'indices': INPUT_INDICES,
        'title': 'Performance index of six control methods in terms of u',
        'rows': {
            'smc_ineso_lss': ('SMC-INESO-LSS', (8.0395, 1.0539, 0.7789, 19.4942)),
            'smc_ineso_prl': ('SMC-INESO-PRL', (8.0689, 1.0423, 0.7836, 18.7945)),
            'smc_ineso_leso': ('SMC-INESO-LESO', (9.5250, 1.4273, 0.8687, 19.5950)),
            'smc_ineso_neso': ('SMC-INESO-NESO', (9.5242, 1.4271, 0.8687, 19.4946)),
            'smc_ineso_no_al': ('SMC-INESO/AL', (10.2945, 1.7876, 0.9234, 23.6942)),
            'smc_ineso': ('SMC-INESO', (7.6173, 0.8134, 0.8182, 16.6953)),
        }},
    4: {'section': '4.2', 'indices': ERROR_INDICES,
        'title': 'Performance index of six control methods in terms of e',
        'rows': {
            'asmc': ('ASMC', (2.8560, 0.4297, 0.5196, 13.7087)),
            'adrc': ('ADRC', (3.3266, 1.2354, 0.7860, 27.4323)),
            'pd_ileso': ('PD-ILESO', (3.5196, 1.1281, 0.9386, 21.1758)),
            'smc_ineso': ('SMC-INESO', (2.6771, 0.1785, 0.3101, 5.5562)),
        }},
    5: {'section': '4.2', 'indices': INPUT_INDICES,
        'title': 'Performance index of six control methods in terms of u',
        'rows': {
            'asmc': ('ASMC', (7.3089, 2.8211, 2.3899, 56.4090)),
            'adrc': ('ADRC', (8.0081, 5.3890, 1.5871, 75.0308)),
            'pd_ileso': ('PD-ILESO', (7.9779, 5.3723, 1.5824, 72.0301)),
            'smc_ineso': ('SMC-INESO', (7.6173, 0.8134, 0.8182, 16.6953)),
        }},
}
"""Table number -> section, title (as printed), indices (columns) and rows
``{controller name: (printed label, printed values in column order)}``."""

INCONSISTENCIES = (
    'SMC-INESO has MEAE 0.1758 in Table 2 but 0.1785 in Table 4, while its MAAE, SDAE, ITAE '
    'and all four input indices are the same in both tables (one run, two digits swapped); '
    'both are kept as printed.',
    'Tables 4 and 5 are titled "six control methods" but list four.',
    'Section 4.2 says SMC-INESO "obtains the best indicators in terms of tracking error and '
    'control input", but in Table 5 ASMC has the smaller MAACI (7.3089 < 7.6173); in Table 3 '
    'SMC-INESO-LSS and -PRL have the smaller SDACI (0.7789, 0.7836 < 0.8182).',
    'MEACI spans 0.8134 (SMC-INESO) to 5.3890 (ADRC) for controllers that all track the same '
    'reference on the same plant; on Eq. 11 the mean input that holds the speed is about '
    '-gamma/f whatever the controller, so a 6.6x spread cannot come from tracking alone: the '
    'paper does not say which u it scores or what gamma(t) and f(t) were (Figs. 5-6 are not '
    'in the text).',
    'SMC-INESO-LESO and -NESO have MAACI, MEACI and SDACI equal to 3-4 digits (9.5250/9.5242, '
    '1.4273/1.4271, 0.8687/0.8687) but MAAE-ITAE that differ by up to 14 %.',
    'PD-ILESO lists "k_p = 10, k_i = 112" for a PD law (Eq. 59 has k_p and k_d); Section 4 '
    'prints k3 = 4 where Remark 1 and Theorem 1 need k3 = 3 k1 = 3 (see DEVIATIONS.md of '
    'roofbolter_control).',
    'The duration of the simulation is not given; if |e| and |u| were uniform, ITAE = MEAE '
    'T^2/2 would give T = 6.1-8.0 s from the rows of Tables 2 and 4, and ITACI = MEACI T^2/2 '
    'would give T = 5.2-6.4 s from Tables 3 and 5.',
)
"""What the printed tables get wrong or leave open, one sentence each."""


def printed(table: int, controller: str, index: str) -> float:
    """
    Return the printed ``index`` of ``controller`` in Table ``table`` (KeyError if absent).

    Parameters
    ----------
    table : int
        2, 3, 4 or 5.
    controller : str
        A controller name of that table.
    index : str
        One of the table's indices (e.g. 'MAAE').

    Returns
    -------
    float
        The printed value, in the paper's units.

    Raises
    ------
    KeyError
        The table or the controller is not printed.
    ValueError
        The index is not a column of the table.
    """
    spec = TABLES[table]
    return spec['rows'][controller][1][spec['indices'].index(index)]


def ranks(values: Sequence[float]) -> List[int]:
    """
    Return the competition ranks of ``values`` (1 = smallest; ties share the best rank).

    Parameters
    ----------
    values : sequence of float
        The values to rank.

    Returns
    -------
    list of int
        The rank of each value, in the order of ``values``.
    """
    return [1 + sum(w < v for w in values) for v in values]


def kendall_tau_b(x: Sequence[float], y: Sequence[float]) -> float:
    """
    Return Kendall's tau-b of two equally long sequences (NaN if either is constant, n < 2).

    ``(n_c - n_d) / sqrt((n_0 - n_x)(n_0 - n_y))`` over all pairs, n_0 = n(n-1)/2, n_x and
    n_y the pairs tied in x and in y.

    Parameters
    ----------
    x, y : sequence of float
        The paired values.

    Returns
    -------
    float
        tau-b in [-1, 1], or NaN.

    Raises
    ------
    ValueError
        The lengths differ.
    """
    if len(x) != len(y):
        raise ValueError('kendall_tau_b: lengths differ (%d, %d)' % (len(x), len(y)))
    concordant = discordant = tied_x = tied_y = 0
    n = len(x)
    for i in range(n):
        for j in range(i + 1, n):
            dx = (x[i] > x[j]) - (x[i] < x[j])
            dy = (y[i] > y[j]) - (y[i] < y[j])
            if dx == 0:
                tied_x += 1
            if dy == 0:
                tied_y += 1
            if dx and dy:
                if dx == dy:
                    concordant += 1
                else:
                    discordant += 1
    pairs = n * (n - 1) // 2
    denominator = math.sqrt((pairs - tied_x) * (pairs - tied_y))
    if denominator == 0.0:
        return math.nan
    return (concordant - discordant) / denominator


def agreement(table: int, measured: Measured) -> Dict[str, Dict[str, Any]]:
    """
    Return the rank agreement of measured values with Table ``table``, per index.

    Parameters
    ----------
    table : int
        2, 3, 4 or 5.
    measured : mapping
        ``{controller name: {index: value}}`` in the paper's units (extra controllers ignored).

    Returns
    -------
    dict
        ``{index: {'tau': float, 'same_best': bool, 'best': [measured best labels],
        'printed_best': [labels], 'smc_ineso_rank': (measured, printed) or None}}``.

    Raises
    ------
    KeyError
        A controller of the table or one of its indices is not in ``measured``.
    """
    spec = TABLES[table]
    names = list(spec['rows'])
    out: Dict[str, Dict[str, Any]] = {}
    for col, index in enumerate(spec['indices']):
        ours = [float(measured[name][index]) for name in names]
        theirs = [spec['rows'][name][1][col] for name in names]
        r_ours, r_theirs = ranks(ours), ranks(theirs)
        best = [spec['rows'][n][0] for n, r in zip(names, r_ours) if r == 1]
        printed_best = [spec['rows'][n][0] for n, r in zip(names, r_theirs) if r == 1]
        out[index] = {
            'tau': kendall_tau_b(ours, theirs),
            'same_best': any(b in best for b in printed_best),
            'best': best, 'printed_best': printed_best,
            'smc_ineso_rank': (r_ours[names.index('smc_ineso')],
                               r_theirs[names.index('smc_ineso')])
            if 'smc_ineso' in names else None,
        }
    return out


def comparison_markdown(table: int, measured: Measured) -> str:
    """
    Return Table ``table`` in Markdown: per method and index the measured and printed value.

    The cell is ``value (rank)``; below the methods, Kendall tau-b, "same best" and the rank of
    SMC-INESO (measured / printed) per index.

    Parameters
    ----------
    table : int
        2, 3, 4 or 5.
    measured : mapping
        As for :func:`agreement`.

    Returns
    -------
    str
        The Markdown table, ending with a newline.

    Raises
    ------
    KeyError
        A controller of the table or one of its indices is not in ``measured``.
    """
    spec = TABLES[table]
    names = list(spec['rows'])
    indices = spec['indices']
    head = ['Control method']
    for index in indices:
        head += ['%s ours' % index, '%s paper' % index]
    lines = ['| ' + ' | '.join(head) + ' |',
             '|' + '|'.join([' --- '] + [' ---: '] * (2 * len(indices))) + '|']
    ours_by_col = [[float(measured[n][index]) for n in names] for index in indices]
    theirs_by_col = [[spec['rows'][n][1][c] for n in names] for c in range(len(indices))]
    ours_ranks = [ranks(col) for col in ours_by_col]
    theirs_ranks = [ranks(col) for col in theirs_by_col]
    for i, name in enumerate(names):
        cells = [spec['rows'][name][0]]
        for c in range(len(indices)):
            cells.append('%.4f (%d)' % (ours_by_col[c][i], ours_ranks[c][i]))
            cells.append('%.4f (%d)' % (theirs_by_col[c][i], theirs_ranks[c][i]))
        lines.append('| ' + ' | '.join(cells) + ' |')
    agree = agreement(table, measured)
    rows = (('Kendall tau-b', lambda a: '%.2f' % a['tau'] if not math.isnan(a['tau']) else '-'),
            ('same best', lambda a: 'yes' if a['same_best'] else 'no (%s)' % ', '.join(a['best'])),
            ('SMC-INESO rank', lambda a: '%d of %d / %d of %d' % (
                a['smc_ineso_rank'][0], len(names), a['smc_ineso_rank'][1], len(names))))
    for label, cell in rows:
        cells = ['*%s*' % label]
        for index in indices:
            cells += [cell(agree[index]), '']
        lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines) + '\n'


def report_markdown(measured: Measured, scenario_name: str = '') -> str:
    """
    Return the four tables beside the printed ones, the agreement, and the inconsistencies.

    Parameters
    ----------
    measured : mapping
        ``{controller name: {index: value}}`` in the paper's units; tables whose methods are
        not all measured are left out (and named).
    scenario_name : str
        Named in the title when not empty.

    Returns
    -------
    str
        The Markdown document.
    """
    out = ['# Tables 2-5: measured beside the paper%s'
           % (' (scenario %r)' % scenario_name if scenario_name else ''), '',
           "Each cell is `value (rank among the table's methods)`. Below each table: Kendall "
           'tau-b between the measured and printed values of that index over the methods (1 = '
           'the same order), whether the best method is the same, and the rank of SMC-INESO '
           '(measured / printed).', '']
    missing: List[str] = []
    for number in sorted(TABLES):
        spec = TABLES[number]
        absent = [n for n in spec['rows'] if n not in measured]
        if absent:
            missing.append('Table %d (no run of %s)' % (number, ', '.join(absent)))
            continue
        out += ['## Table %d (Section %s): %s' % (number, spec['section'], spec['title']), '',
                comparison_markdown(number, measured)]
    if missing:
        out += ['Left out: %s.' % '; '.join(missing), '']
    out += ["## The paper's own inconsistencies", '']
    out += ['* ' + text for text in INCONSISTENCIES]
    out.append('')
    return '\n'.join(out)
