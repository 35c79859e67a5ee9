"""The typed public API (issues #11 item 5, #18 item 3): mypy, annotations, docs, ``py.typed``.

The checks, so the rule cannot rot if one of them changes:

* :data:`TYPED_MODULES` is every module of the packages of ``src/`` (their ``__init__``
  included, the tests and ``setup.py`` aside);
* mypy (``mypy.ini`` at the repository root) is clean on :data:`TYPED_MODULES`;
* every public function and method of those modules annotates every parameter (``self``
  and ``cls`` aside) and its return (an AST scan, independent of mypy's settings);
* every public function and method of those modules is documented, numpydoc style (the
  rule is :func:`missing_docs`'s);
* every Python package in ``src/`` ships a ``py.typed`` marker that its ``setup.py``
  installs (PEP 561), so other packages' type checkers read the annotations.

Public: a module-level function or class whose name does not start with ``_``; of a public
class, a method whose name does not start with ``_`` (ROS callbacks included), its
``__init__`` and ``__call__``.
"""

import ast
import configparser
import glob
import os
import re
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
                       'realtime', 'verdict', '__init__'),
    'roofbolter_control': ('factory', 'base', 'params', 'registry', 'nominal', 'errors',
                           'presets', 'stepper', 'sessions', 'sliding', 'observers', 'adaptation',
                           'transition', 'deadzone', 'si', 'params_doc', 'bench', 'health',
                           '_yaml', 'adrc', 'controller_node', 'laws', 'params_ros',
                           'records', 'smc', '__init__'),
    'roofbolter_plant': ('hydraulics', 'params', 'equations', 'reduced', 'scenario',
                         'scenario_parser', 'scenario_parts', 'session', 'admission', 'errors',
                         '__init__', 'plant_node'),
    'roofbolter_analysis': ('bag', 'writer', 'bag_repair', 'metadata', 'loss', 'scoring',
                            'compare', 'paper_tables', 'plots', 'msgdefs', 'topics',
                            'live_view', 'bench_scoring', 'bench_graph', 'bench_net',
                            'launch_check', 'launch_domain', 'launch_lifecycle', 'launch_procs',
                            'launch_rigs', 'netlab', 'pingpong', 'recorder_node', 'recover',
                            'replay_node', 'runfiles', '__init__', 'launcher'),
    'roofbolter_study': ('indices', 'spec', 'scalar_loop', 'batch', 'reduced_loop', 'study',
                         'report', 'tune', 'margins', 'noise_sweep', 'deviations', 'cache',
                         'loopgain', 'campaign', '__init__', 'compiled_loop', 'compiled_inputs',
                         'bench_compiled_loop', 'runconfig'),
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


def _decorators(fn):
    names = []
    for d in fn.decorator_list:
        d = d.func if isinstance(d, ast.Call) else d
        if isinstance(d, ast.Name):
            names.append(d.id)
        elif isinstance(d, ast.Attribute):
            names.append(d.attr)
    return names


#: A numpydoc section header: its title, then a line of dashes at the same indentation.
_PARAMETERS = re.compile(r'^([ \t]*)Parameters[ \t]*\n\1-{3,}[ \t]*\n', re.M)


def documented_parameters(doc):
    """
    Return the names the numpydoc ``Parameters`` section of ``doc`` documents, or None.

    Each entry of the section starts at the header's indentation: ``name : type``, or
    ``a, b : type`` for several, or the bare name; ``*args`` and ``**kwargs`` count without
    their stars.  The section ends at a line less indented than its header or at the next
    section's dashes.
    """
    match = _PARAMETERS.search(doc)
    if match is None:
        return None
    indent = len(match.group(1))
    lines = doc[match.end():].split('\n')
    names = set()
    for line, below in zip(lines, lines[1:] + ['']):
        if not line.strip():
            continue
        depth = len(line) - len(line.lstrip())
        if depth < indent or re.match(r'^\s*-{3,}\s*$', below):
            break                                # dedent, or the next section's title
        if depth == indent:
            head = line.strip().split(' : ')[0]
            names.update(n.strip().lstrip('*') for n in head.split(','))
    return names


def missing_docs(source, where='<source>'):
    """
    Return ``'where:line name: what'`` for each public def of ``source`` not documented.

    The rule (numpydoc):

    * every public function and method has a docstring; a constructor's may be its class's
      (``@overload`` stubs and property setters and deleters aside: the implementation's
      and the property's docstring are theirs);
    * one with two or more parameters (a method's ``self``/``cls`` aside; ``*args`` and
      ``**kwargs`` count) documents every one of them: in a ``Parameters`` section (the
      title over a line of dashes, :func:`documented_parameters`), or, where there is no such
      section, in its prose as a literal (the name inside a double-backquoted span, e.g.
      ````y```` or ````bu = f_hat u````: the compact form of the scalar kernels, whose modules
      keep under their line limit); a constructor's may be in its class's docstring.  One
      parameter may be described in the summary's prose.

    Parameters
    ----------
    source : str
        Python source text.
    where : str, optional
        Names the file in the messages.

    Returns
    -------
    list of str
        One entry per function or method without a docstring, without a Parameters section
        or with parameters the section does not name; empty when all are documented.
    """
    out = []

    def check(fn, owner, cls=None):
        decorators = _decorators(fn)
        if {'overload', 'setter', 'deleter'} & set(decorators):
            return
        name = owner + '.' + fn.name if owner else fn.name
        docs = [ast.get_docstring(fn)]
        if fn.name == '__init__' and cls is not None:
            docs.append(ast.get_docstring(cls))
        docs = [d for d in docs if d]
        if not docs:
            out.append('%s:%d %s: no docstring' % (where, fn.lineno, name))
            return
        args = fn.args
        params = args.posonlyargs + args.args + args.kwonlyargs
        if owner and params and 'staticmethod' not in decorators:
            params = params[1:]                  # self or cls
        params = [a.arg for a in params + [args.vararg, args.kwarg] if a is not None]
        if len(params) < 2:
            return
        sections = [s for s in map(documented_parameters, docs) if s is not None]
        if sections:
            lacking = [p for p in params if not any(p in s for s in sections)]
            if lacking:
                out.append('%s:%d %s: Parameters lacks %s' % (where, fn.lineno, name,
                                                              ', '.join(lacking)))
            return
        literals = {word for d in docs for span in re.findall(r'``(.+?)``', d, re.S)
                    for word in re.findall(r'[A-Za-z_]\w*', span)}
        lacking = [p for p in params if p not in literals]
        if len(lacking) == len(params):
            out.append('%s:%d %s: no Parameters section' % (where, fn.lineno, name))
        elif lacking:
            out.append('%s:%d %s: neither a Parameters section nor the prose names %s'
                       % (where, fn.lineno, name, ', '.join(lacking)))

    defs = (ast.FunctionDef, ast.AsyncFunctionDef)
    for node in ast.parse(source).body:
        if isinstance(node, defs) and not node.name.startswith('_'):
            check(node, '')
        elif isinstance(node, ast.ClassDef) and not node.name.startswith('_'):
            for item in node.body:
                if isinstance(item, defs) and _is_public(item.name):
                    check(item, node.name, node)
    return out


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


def test_every_module_of_src_is_typed():
    found = set()
    for path in glob.glob(os.path.join(ROOT, 'src', '*', '*', '*.py')):
        pkg, folder, name = path.split(os.sep)[-3:]
        if pkg == folder:                        # src/<pkg>/<pkg>/: not test/, not setup.py
            found.add((pkg, name[:-3]))
    typed = {(pkg, mod) for pkg, mods in TYPED_MODULES.items() for mod in mods}
    assert sorted(found - typed) == [], 'add to TYPED_MODULES and mypy.ini'
    assert sorted(typed - found) == [], 'no such module'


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


def test_public_functions_are_documented():
    problems = []
    for path in _module_paths():
        with open(os.path.join(ROOT, path), encoding='utf-8') as f:
            problems += missing_docs(f.read(), path)
    assert not problems, 'public functions not documented (numpydoc):\n' + '\n'.join(
        problems)


def test_docs_scan_finds_what_is_missing():
    source = '\n'.join([
        'def one(a: int) -> int:',
        '    """Return a."""',
        'def two(a: int, *rest: int) -> int:',
        '    """Sum."""',
        'def prose(a: int, b: int) -> int:',
        '    """Return ``a + b``."""',
        'def half(a: int, b: int) -> int:',
        '    """Return ``a`` plus b."""',
        'def listed(a: int, b: int, c: int, **kw: int) -> int:',
        '    """',
        '    Sum.',
        '',
        '    Parameters',
        '    ----------',
        '    a, b : int',
        '        Two of them,',
        '        described.',
        '    **kw',
        '        More.',
        '',
        '    Returns',
        '    -------',
        '    c : int',
        '    """',
        'def bare(a: int) -> int: ...',
        'def _private(a, b): ...',
        'class Public:',
        '    """',
        '    A class.',
        '',
        '    Parameters',
        '    ----------',
        '    x, y : int',
        '    """',
        '    def __init__(self, x: int, y: int) -> None: ...',
        '    @property',
        '    def value(self) -> int:',
        '        """The value."""',
        '    @value.setter',
        '    def value(self, v: int) -> None: ...',
        '    def method(self, y: int) -> None: ...',
        '    @staticmethod',
        '    def static(a: int, b: int) -> None:',
        '        """Parameters\n        ----------\n        a : int\n        """',
        '    def _helper(self, z): ...',
        'class _Hidden:',
        '    def method(self, v): ...',
    ])
    assert missing_docs(source, 'm.py') == [
        'm.py:3 two: no Parameters section',
        'm.py:7 half: neither a Parameters section nor the prose names b',
        'm.py:9 listed: Parameters lacks c',
        'm.py:25 bare: no docstring',
        'm.py:41 Public.method: no docstring',
        'm.py:43 Public.static: Parameters lacks b',
    ]
    assert documented_parameters('Sum.') is None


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
