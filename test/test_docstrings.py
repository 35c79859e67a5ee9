"""Module docstrings are short, and docs/modules.md maps every module (issue 18, item 5).

A module's docstring says what the module is and why, with the usage line(s) of a command;
reference material (parameters, rules, exit statuses at length) lives in docs/modules.md,
benchmark figures in the benchmarks' own output.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'
MODULES_MD = ROOT / 'docs' / 'modules.md'
MAX_LINES = 15


def _modules():
    """Return (dotted name, path) of every module of every package under src/."""
    found = []
    for path in sorted(SRC.glob('*/*/*.py')):
        package = path.parent.name
        if package != path.parent.parent.name:
            continue
        name = package if path.stem == '__init__' else '%s.%s' % (package, path.stem)
        found.append((name, path))
    return found


def test_there_are_modules():
    names = {name for name, _ in _modules()}
    assert {'roofbolter_study.scalar_loop', 'roofbolter_analysis.bag_repair'} <= names


@pytest.mark.parametrize('name,path', _modules(), ids=[n for n, _ in _modules()])
def test_a_module_has_a_short_docstring(name, path):
    doc = ast.get_docstring(ast.parse(path.read_text(encoding='utf-8')), clean=False)
    assert doc and doc.strip(), '%s has no module docstring' % name
    lines = doc.strip('\n').splitlines()
    assert len(lines) <= MAX_LINES, (
        '%s: module docstring of %d lines (at most %d: what and why, usage; the rest '
        'belongs in docs/modules.md)' % (name, len(lines), MAX_LINES))


def test_docs_modules_md_names_every_module():
    text = MODULES_MD.read_text(encoding='utf-8')
    missing = [name for name, _ in _modules() if '`%s`' % name not in text]
    assert not missing, 'docs/modules.md does not name %s' % missing


def test_docs_modules_md_names_no_module_that_is_gone():
    text = MODULES_MD.read_text(encoding='utf-8')
    names = {name for name, _ in _modules()}
    listed = {line.split('`')[1] for line in text.splitlines()
              if line.startswith('* `roofbolter_')}
    assert listed <= names, sorted(listed - names)
