"""The typed public API (issue #11 item 5): mypy, complete annotations, ``py.typed``.

Three checks, so the rule cannot rot if one of them changes:

* mypy (``mypy.ini`` at the repository root) is clean on :data:`TYPED_MODULES`;
* every public function and method of those modules annotates every parameter (``self``
  and ``cls`` aside) and its return (an AST scan, independent of mypy's settings);
* every Python package in ``src/`` ships a ``py.typed`` marker that its ``setup.py``
  installs (PEP 561), so other packages' type checkers read the annotations.
"""

import ast
import configparser
import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MYPY_INI = os.path.join(ROOT, 'mypy.ini')

#: The ament_python packages of ``src/``; a new package is one more name here.
PACKAGES = ('roofbolter_ros', 'roofbolter_plant', 'roofbolter_control', 'roofbolter_analysis',
            'roofbolter_study')

#: Package -> the modules whose public API is typed and checked by mypy.
TYPED_MODULES = {
    'roofbolter_ros': ('names', 'yamlio', 'node', 'qos', 'diagnostics', 'flow', 'lifecycle',
                       'realtime', 'verdict'),
    'roofbolter_control': ('factory', 'base', 'params', 'registry', 'nominal', 'errors',
                           'presets', 'stepper', 'sessions', 'sliding', 'observers', 'adaptation',
                           'transition', 'deadzone', 'si', 'paramdoc', 'bench', 'health',
                           '_yaml', 'adrc', 'controller_node', 'laws', 'param_descriptors',
                           'records', 'smc'),
    'roofbolter_plant': ('hydraulics', 'params', 'equations', 'reduced', 'scenario',
                         'scenario_file', 'scenario_types', 'session', 'admission', 'errors',
                         'plant_node'),
    'roofbolter_analysis': ('bag', 'writer', 'recovery', 'metadata', 'loss', 'scoring',
                            'compare', 'paper_tables', 'plots', 'msgdefs', 'topics',
                            'live_view', 'bench_scoring', 'bench_graph', 'bench_net',
                            'launch_check', 'launch_domain', 'launch_lifecycle', 'launch_procs',
                            'launch_rigs', 'netlab', 'pingpong', 'recorder_node', 'recover',
                            'replay_node', 'runfiles', 'launcher'),
    'roofbolter_study': ('indices', 'spec', 'run', 'batch', 'simulate', 'study', 'report',
                         'tune', 'margins', 'noise', 'deviations', 'cache', 'loopgain',
                         'campaign', 'runconfig'),
}

#: Dunder methods that are public API (the constructor and calling an instance).
PUBLIC_DUNDERS = ('__init__', '__call__')


def _module_paths():
    return [os.path.join('src', pkg, pkg, mod + '.py')
            for pkg, mods in TYPED_MODULES.items() for mod in mods]


def _is_public(name):
    return not name.startswith('_') or name in PUBLIC_DUNDERS


def _is_static(fn):
    return any(isinstance(d, ast.Name) and d.id == 'staticmethod' for d in fn.decorator_list)


def missing_annotations(source, where='<source>'):
    """
    Return ``'where:line name: what'`` for each public def of ``source`` lacking annotations.

    Parameters
    ----------
    source : str
        Python source text.
    where : str, optional
        Names the file in the messages.

    Returns
    -------
    list of str
        One entry per function or method with a parameter (other than the ``self``/``cls``
        of a method) or the return left unannotated; empty when all are annotated.
    """
    out = []

    def check(fn, owner):
        args = fn.args
        params = args.posonlyargs + args.args + args.kwonlyargs
        if owner and params and not _is_static(fn):
            params = params[1:]                  # self or cls
        lacking = [a.arg for a in params if a.annotation is None]
        for star, a in (('*', args.vararg), ('**', args.kwarg)):
            if a is not None and a.annotation is None:
                lacking.append(star + a.arg)
        if fn.returns is None:
            lacking.append('return')
        if lacking:
            name = owner + '.' + fn.name if owner else fn.name
            out.append('%s:%d %s: %s' % (where, fn.lineno, name, ', '.join(lacking)))

    defs = (ast.FunctionDef, ast.AsyncFunctionDef)
    for node in ast.parse(source).body:
        if isinstance(node, defs) and not node.name.startswith('_'):
            check(node, '')
        elif isinstance(node, ast.ClassDef) and not node.name.startswith('_'):
            for item in node.body:
                if isinstance(item, defs) and _is_public(item.name):
                    check(item, node.name)
    return out


def test_mypy_config_lists_the_typed_modules():
    config = configparser.ConfigParser()
    assert config.read(MYPY_INI), 'no mypy.ini at the repository root'
    section = config['mypy']
    files = [f.strip().replace('$MYPY_CONFIG_FILE_DIR/', '')
             for f in section['files'].split(',') if f.strip()]
    assert sorted(files) == sorted(_module_paths())
    assert section['python_version'] == '3.11'
    for key in ('disallow_incomplete_defs', 'check_untyped_defs', 'warn_unused_ignores'):
        assert section.getboolean(key), key
    assert section['follow_imports'] == 'silent'


def test_mypy_is_clean(tmp_path):
    cmd = [sys.executable, '-m', 'mypy', '--config-file', MYPY_INI,
           '--cache-dir', str(tmp_path / 'mypy_cache'), '--no-error-summary']
    done = subprocess.run(cmd, cwd=str(tmp_path), capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 0, 'mypy failed (%s):\n%s%s' % (
        ' '.join(cmd), done.stdout, done.stderr)


def test_public_functions_are_annotated():
    problems = []
    for path in _module_paths():
        with open(os.path.join(ROOT, path), encoding='utf-8') as f:
            problems += missing_annotations(f.read(), path)
    assert not problems, 'public functions without complete annotations:\n' + '\n'.join(
        problems)


def test_annotation_scan_finds_what_is_missing():
    source = '\n'.join([
        'def typed(a: int, *b: int, c: int = 0, **d: int) -> int: ...',
        'def untyped(a, b: int) -> int: ...',
        'def no_return(a: int): ...',
        'def _private(a): ...',
        'class Public:',
        '    def __init__(self, x): ...',
        '    def method(self, y: int) -> None: ...',
        '    def _helper(self, z): ...',
        '    @staticmethod',
        '    def static(w) -> None: ...',
        '    @classmethod',
        '    def make(cls, *args, **kw) -> None: ...',
        'class _Hidden:',
        '    def method(self, v): ...',
    ])
    assert missing_annotations(source, 'm.py') == [
        'm.py:2 untyped: a',
        'm.py:3 no_return: return',
        'm.py:6 Public.__init__: x, return',
        'm.py:10 Public.static: w',
        'm.py:12 Public.make: *args, **kw',
    ]


def test_every_package_in_src_is_listed():
    found = sorted(d for d in os.listdir(os.path.join(ROOT, 'src'))
                   if os.path.isfile(os.path.join(ROOT, 'src', d, 'setup.py')))
    assert found == sorted(PACKAGES), 'add the new package to test_types.PACKAGES'


@pytest.mark.parametrize('package', PACKAGES)
def test_package_ships_py_typed(package):
    marker = os.path.join(ROOT, 'src', package, package, 'py.typed')
    assert os.path.isfile(marker), 'missing ' + marker
    with open(os.path.join(ROOT, 'src', package, 'setup.py'), encoding='utf-8') as f:
        tree = ast.parse(f.read())
    data = [kw.value for node in ast.walk(tree) if isinstance(node, ast.Call)
            for kw in node.keywords if kw.arg == 'package_data']
    assert len(data) == 1, '%s/setup.py: no package_data' % package
    shipped = [elt.value for node in ast.walk(data[0]) if isinstance(node, ast.List)
               for elt in node.elts if isinstance(elt, ast.Constant)]
    assert 'py.typed' in shipped, '%s/setup.py: package_data lacks py.typed' % package
