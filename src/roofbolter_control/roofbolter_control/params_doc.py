"""Write ``PARAMETERS.md``, the reference of every controller parameter, from the core's table.

``python -m roofbolter_control.params_doc`` prints it; ``--output PATH`` writes it; ``--check
PATH`` exits 1 when the file differs from the table (a test runs the same comparison). The
table is :data:`roofbolter_control.params.PARAMETERS`; the controllers taking each parameter
come from :mod:`roofbolter_control.registry`.
"""

import argparse
import math
import sys
from typing import List, Optional

from roofbolter_control.params import PAPER_UNITS
from roofbolter_control.params import Param
from roofbolter_control.params import PARAMETERS
from roofbolter_control.registry import CONTROLLER_NAMES
from roofbolter_control.registry import CONTROLLERS


def _end(x: float) -> str:
    if math.isinf(x):
        return 'inf' if x > 0 else '-inf'
    return '%g' % x


def _range(p: Param) -> str:
    if p.kind == 'bool':
        return 'true, false'
    if p.kind == 'choice':
        return ', '.join("'%s'" % c for c in p.choices)
    left = '(' if p.low_open or math.isinf(p.low) else '['
    right = ')' if p.high_open or math.isinf(p.high) else ']'
    text = '%s%s, %s%s' % (left, _end(p.low), _end(p.high), right)
    if p.kind == 'int':
        text += ', integer'
    if p.automatic:
        text += ' or null (automatic; ROS: 0)'
    return text


def _users(name: str) -> str:
    users = [n for n in CONTROLLER_NAMES if name in CONTROLLERS[n].param_names()]
    if len(users) == len(CONTROLLER_NAMES):
        return 'all'
    return ', '.join(users)


def markdown() -> str:
    """
    Return the text of ``PARAMETERS.md``.

    Returns
    -------
    str
        A Markdown document: one table row per parameter (name, meaning, unit and SI form,
        paper equation, range, the controllers that take it).
    """
    lines: List[str] = [
        '# Controller parameters',
        '',
        'Generated from the table `roofbolter_control.params.PARAMETERS` by '
        '`python -m roofbolter_control.params_doc --output PARAMETERS.md`; do not edit by hand '
        '(a test compares this file with the table). The controller node declares each '
        'parameter with the same description and range (`ros2 param describe /controller '
        '<name>`).',
        '',
        "Gains marked *%s* are given in the paper's nondimensional units; the SI column is "
        'what the controller runs with the time scale sigma (1/s), the speed scale S (rad/s) '
        'and the nominal gain f_nom ((rad/s^3)/A) of the hydraulic preset '
        '(`roofbolter_control/presets.py`). Options (true/false or a name) select a variant '
        'of an equation; they are not gains. A range `(a, b)` excludes its ends, `[a, b]` '
        'includes them; ROS declares an open end as the nearest double inside it. Rules '
        'binding two parameters: h0 > h, f_min <= f_nominal <= f_max, u_min < 0 < u_max, '
        'neso_alpha3 < neso_alpha2 < neso_alpha1.' % PAPER_UNITS,
        '',
        '| Parameter | Meaning | Unit (SI form) | Paper | Range | Controllers |',
        '|---|---|---|---|---|---|',
    ]
    for name, p in PARAMETERS.items():
        unit = p.unit if p.unit != '-' else 'option'
        if p.si:
            unit += '; SI: %s' % p.si
        row = (name, p.meaning, unit, p.equation, _range(p), _users(name))
        lines.append('| %s |' % ' | '.join('`%s`' % row[0] if i == 0 else
                                           str(c).replace('|', '\\|')
                                           for i, c in enumerate(row)))
    return '\n'.join(lines) + '\n'


def main(argv: Optional[List[str]] = None) -> int:
    """
    Print, write or check ``PARAMETERS.md``.

    Parameters
    ----------
    argv : list of str or None
        Command-line arguments (None: ``sys.argv[1:]``).

    Returns
    -------
    int
        0, or 1 when ``--check`` finds a difference, 2 when the file cannot be read or written.
    """
    ap = argparse.ArgumentParser(prog='params_doc', description=__doc__.split('\n')[0])
    group = ap.add_mutually_exclusive_group()
    group.add_argument('--output', metavar='PATH', help='write the document to PATH')
    group.add_argument('--check', metavar='PATH', help='exit 1 if PATH differs from the table')
    args = ap.parse_args(argv)
    text = markdown()
    try:
        if args.output:
            with open(args.output, 'w', encoding='utf-8') as f:
                f.write(text)
        elif args.check:
            with open(args.check, encoding='utf-8') as f:
                if f.read() != text:
                    print('params_doc: %s differs from the parameter table: regenerate it with '
                          '--output' % args.check, file=sys.stderr)
                    return 1
        else:
            sys.stdout.write(text)
    except OSError as err:
        print('params_doc: error: %s' % err, file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    sys.exit(main())
