"""Names a newcomer reads without a map (issue 18, item 5).

* every command (``console_scripts`` of every ``src/*/setup.py``) is snake_case, and a command
  named like a module of its own package runs that module;
* the controller names and the index names are spelled out once: in
  :mod:`roofbolter_control.registry` and :mod:`roofbolter_study.indices`. Any other module
  that writes five of the nine controller names (or four of the eight index names) in one
  tuple, list or set literal, or as the keys of one dict literal, fails here: import the
  registry instead.
"""

import ast
from pathlib import Path
import re

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'
COMMAND = re.compile(r'^[a-z][a-z0-9_]*$')

CONTROLLER_NAMES = {'smc_ineso', 'smc_ineso_lss', 'smc_ineso_prl', 'smc_ineso_leso',
                    'smc_ineso_neso', 'smc_ineso_no_al', 'asmc', 'adrc', 'pd_ileso'}
INDEX_NAMES = {'MAAE', 'MEAE', 'SDAE', 'ITAE', 'MAACI', 'MEACI', 'SDACI', 'ITACI'}
#: module -> the names it is the one definition of
REGISTRIES = {
    'roofbolter_control/registry.py': CONTROLLER_NAMES,
    'roofbolter_study/indices.py': INDEX_NAMES,
}
#: module -> why it may key a literal by the names anyway (data, not a list of the names)
DATA = {
    'roofbolter_analysis/paper_tables.py': "the paper's printed Tables 2-5, row by row",
}
#: names -> how many of them in one literal count as the list spelled again
THRESHOLDS = ((CONTROLLER_NAMES, 5), (INDEX_NAMES, 4))


def _console_scripts():
    """Return (package, command, module, function) of every console_scripts entry."""
    entries = []
    for setup in sorted(SRC.glob('*/setup.py')):
        for node in ast.walk(ast.parse(setup.read_text(encoding='utf-8'))):
            if not (isinstance(node, ast.Dict) and any(
                    isinstance(k, ast.Constant) and k.value == 'console_scripts'
                    for k in node.keys)):
                continue
            for key, value in zip(node.keys, node.values):
                if isinstance(key, ast.Constant) and key.value == 'console_scripts':
                    for elt in value.elts:
                        name, target = (s.strip() for s in elt.value.split('='))
                        module, func = target.split(':')
                        entries.append((setup.parent.name, name, module, func))
    return entries


def _modules(package):
    return {p.stem for p in (SRC / package / package).glob('*.py')}


def test_there_are_commands_and_study_report_is_one():
    names = {name for _, name, _, _ in _console_scripts()}
    assert {'study_report', 'noise_sweep', 'batch', 'study', 'recover'} <= names
    assert 'study-report' not in names


@pytest.mark.parametrize('package,name,module,func', _console_scripts())
def test_a_command_is_snake_case_and_runs_an_existing_function(package, name, module, func):
    assert COMMAND.match(name), '%s: command %r is not snake_case' % (package, name)
    pkg, _, mod = module.partition('.')
    assert pkg == package and mod in _modules(package), (name, module)
    tree = ast.parse((SRC / package / package / (mod + '.py')).read_text(encoding='utf-8'))
    assert func in {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}, (name, func)


@pytest.mark.parametrize('package,name,module,func', _console_scripts())
def test_a_command_named_like_a_module_runs_that_module(package, name, module, func):
    if name in _modules(package):
        assert module == '%s.%s' % (package, name), (name, module)


def _sources():
    return sorted(p for p in SRC.glob('*/*/*.py') if p.parent.name == p.parent.parent.name)


@pytest.mark.parametrize('path', _sources(), ids=lambda p: str(p.relative_to(SRC)))
def test_the_controller_and_index_names_are_spelled_only_in_their_registry(path):
    rel = '%s/%s' % (path.parent.name, path.name)
    for node in ast.walk(ast.parse(path.read_text(encoding='utf-8'))):
        if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
            elts = node.elts
        elif isinstance(node, ast.Dict) and rel not in DATA:
            elts = [k for k in node.keys if k is not None]
        else:
            continue
        words = {e.value for e in elts
                 if isinstance(e, ast.Constant) and isinstance(e.value, str)}
        for names, threshold in THRESHOLDS:
            if REGISTRIES.get(rel) is names:
                continue
            found = words & names
            assert len(found) < threshold, (
                '%s:%d spells %s again; import them from %s' % (
                    rel, node.lineno, sorted(found),
                    next(m for m, n in REGISTRIES.items() if n is names)))


def test_the_registries_hold_the_names_the_scan_looks_for():
    from roofbolter_control.registry import CONTROLLER_NAMES as registered
    from roofbolter_study.indices import INDICES
    assert set(registered) == CONTROLLER_NAMES
    assert set(INDICES) == INDEX_NAMES


def test_the_sections_of_compare_are_the_rows_of_the_paper_tables():
    from roofbolter_analysis import compare
    from roofbolter_analysis.paper_tables import TABLES
    assert compare.SECTION_41 == tuple(TABLES[2]['rows']) == tuple(TABLES[3]['rows'])
    assert compare.SECTION_42 == tuple(TABLES[4]['rows']) == tuple(TABLES[5]['rows'])
