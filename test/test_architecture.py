"""The package dependency graph of docs/architecture.md (Architecture), checked by parsing imports.

Every ``import`` and ``from ... import`` in the packages' Python modules (function-level ones
included: a lazy import is still a dependency), every ``importlib.import_module`` /
``__import__`` call, and every string literal that names another roofbolter package (a file
found by path is a dependency too) is read with :mod:`ast`; nothing is imported. The tree is
parsed once per test session (:func:`_scan`).
"""

import ast
import functools
from pathlib import Path
import re
import sys
import xml.etree.ElementTree as ET

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'
PACKAGES = ('roofbolter_ros', 'roofbolter_plant', 'roofbolter_control', 'roofbolter_study',
            'roofbolter_analysis')
OURS = PACKAGES + ('roofbolter_msgs',)

#: The ROS-glue modules: the only ones of a package that may import rclpy.
NODE_MODULES = {
    'roofbolter_plant': {'plant_node'},
    'roofbolter_control': {'controller_node', 'params_ros'},
}

#: package -> the roofbolter packages its modules may import (docs/architecture.md, Architecture).
ALLOWED = {
    'roofbolter_ros': {'roofbolter_msgs'},
    'roofbolter_plant': {'roofbolter_ros', 'roofbolter_msgs'},
    'roofbolter_control': {'roofbolter_ros', 'roofbolter_msgs', 'roofbolter_plant'},
    'roofbolter_study': {'roofbolter_ros', 'roofbolter_plant', 'roofbolter_control'},
    'roofbolter_analysis': {'roofbolter_ros', 'roofbolter_msgs', 'roofbolter_plant',
                            'roofbolter_control', 'roofbolter_study'},
}

#: (package, kind of module) -> modules of other roofbolter packages it may import; kind is
#: 'core' (not a node module) or 'node'. Anything not listed is covered by ALLOWED alone.
CORE_LIMITS = {
    # the control core: designed from a nominal plant passed in; only the YAML reader is shared
    'roofbolter_control': {'roofbolter_ros.yamlio'},
    # the plant core: the YAML reader and the names of PlantStatus states
    'roofbolter_plant': {'roofbolter_ros.yamlio', 'roofbolter_ros.names'},
    # the study: of the ROS contract only its pure modules
    'roofbolter_study': {'roofbolter_ros.yamlio', 'roofbolter_ros.names'},
}

#: module -> the other roofbolter packages it depends on by name, in a string literal (a file
#: found by path, a module run in another process, a type named). Every other literal that
#: names another roofbolter package fails the test.
DATA_DEPENDENCIES = {
    # the design plant file config/hydraulics.yaml (NominalPlant.default)
    'roofbolter_control.nominal': {'roofbolter_plant'},
    # the message types a rig's topics carry ('roofbolter_msgs/msg/...', no import)
    'roofbolter_ros.names': {'roofbolter_msgs'},
    # the nodes it starts (python -m roofbolter_plant.plant_node, ...)
    'roofbolter_analysis.launcher': {'roofbolter_plant', 'roofbolter_control'},
    # the labels of the files hashed into the study cache's code version
    'roofbolter_study.scalar_loop': {'roofbolter_control'},
}

#: module -> why it imports modules whose names are computed at run time (the only ones).
DYNAMIC_IMPORTS = {
    'roofbolter_ros.node': 'message_class: a message type by its name (pkg/msg/Type)',
}

#: Modules that import no ROS package at all (rclpy, rosidl messages) in any package.
ROS_MODULES = ('rclpy', 'rosidl_runtime_py', 'roofbolter_msgs', 'rosgraph_msgs',
               'builtin_interfaces', 'rcl_interfaces', 'lifecycle_msgs', 'std_msgs',
               'diagnostic_msgs')

#: Imported top-level module of a third-party Python package -> its rosdep key, the name a
#: package.xml declares. Keys ending in ``-pip`` are not in rosdistro's python.yaml (checked
#: against rosdistro as of 2026-08, which has python3-rosbags-pip only): rosdep cannot
#: resolve them, so on a full ROS install they come from PyPI with ``requirements.txt``
#: (docs/architecture.md, What is here: on a full ROS 2 install).
THIRD_PARTY = {
    'numpy': 'python3-numpy',
    'yaml': 'python3-yaml',
    'scipy': 'python3-scipy',
    'matplotlib': 'python3-matplotlib',
    'numba': 'python3-numba',
    'tqdm': 'python3-tqdm',
    'psutil': 'python3-psutil',
    'rosbags': 'python3-rosbags-pip',
    'mcap': 'python3-mcap-pip',
    'foxglove': 'python3-foxglove-sdk-pip',
    'dask': 'python3-dask-pip',
    'distributed': 'python3-distributed-pip',
    'zstandard': 'python3-zstandard-pip',
    'lz4': 'python3-lz4-pip',
    'control': 'python3-control-pip',
}

#: ROS packages imported as Python modules: declared in package.xml under their own name.
ROS_PACKAGES = ('rclpy', 'rosidl_runtime_py', 'ament_index_python', 'rosgraph_msgs',
                'builtin_interfaces', 'rcl_interfaces', 'lifecycle_msgs', 'std_msgs',
                'diagnostic_msgs', 'roofbolter_msgs')


def _modules(package):
    base = SRC / package / package
    return sorted(p for p in base.rglob('*.py'))


def _module_name(package, path):
    rel = path.relative_to(SRC / package).with_suffix('')
    parts = list(rel.parts)
    if parts[-1] == '__init__':
        parts = parts[:-1]
    return '.'.join(parts)


def _real_module(name):
    """Return the module file of ours ``name`` is (or is in): itself, a parent, or None."""
    parts = name.split('.')
    while parts:
        candidate = '.'.join(parts)
        top = parts[0]
        if top in PACKAGES:
            path = SRC / top / Path(*parts)
            if path.with_suffix('.py').is_file() or (path / '__init__.py').is_file():
                return candidate
        parts = parts[:-1]
    return None


def _docstrings(tree):
    """Return the ids of the Constant nodes that are docstrings (not data)."""
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            for stmt in node.body:
                if isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant):
                    ids.add(id(stmt.value))
    return ids


def _called_name(call):
    func = call.func
    if isinstance(func, ast.Attribute):
        return func.attr
    return getattr(func, 'id', None)


def _parse(package, own, is_init, text):
    """
    Return (imports, dynamic, literals) of one module's source ``text``.

    imports: absolute names of the modules it imports (statements, and import calls with a
    literal name); dynamic: the source of import calls whose name is computed; literals: the
    roofbolter packages other than its own that a non-docstring string literal names.
    """
    tree = ast.parse(text, own)
    pkg_parts = own.split('.') if is_init else own.split('.')[:-1]
    docs = _docstrings(tree)
    imports, dynamic, literals = set(), [], set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imports.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg_parts[:len(pkg_parts) - node.level + 1]
                mod = '.'.join(base + ([node.module] if node.module else []))
            else:
                mod = node.module
            subs = ['%s.%s' % (mod, alias.name) for alias in node.names]
            modules = [name for name in subs if _real_module(name) == name]
            imports.update(modules)                 # from pkg import module
            if len(modules) < len(subs):            # from module import name
                imports.add(mod)
        elif isinstance(node, ast.Call) and _called_name(node) in ('import_module',
                                                                   '__import__'):
            arg = node.args[0] if node.args else None
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                imports.add(arg.value)
            else:
                dynamic.append(ast.unparse(node))
        elif (isinstance(node, ast.Constant) and isinstance(node.value, str)
              and id(node) not in docs):
            for name in OURS:
                if name != package and re.match(r'%s($|[/.])' % name, node.value):
                    literals.add(name)
    return imports, dynamic, literals


@functools.lru_cache(maxsize=None)
def _scan():
    """Parse every module of every package once: {module: (package, imports, dyn, literals)}."""
    out = {}
    for package in PACKAGES:
        for path in _modules(package):
            own = _module_name(package, path)
            text = path.read_text(encoding='utf-8')
            out[own] = (package,) + _parse(package, own, path.name == '__init__.py', text)
    return out


def _edges():
    for module, (package, imports, _, _) in _scan().items():
        for imported in imports:
            yield package, module, imported


def _is_node(package, module):
    return module.split('.')[-1] in NODE_MODULES.get(package, ())


def test_the_scan_finds_every_package_and_its_imports():
    scan = _scan()
    for package in PACKAGES:
        modules = [m for m, (pkg, _, _, _) in scan.items() if pkg == package]
        assert package in modules, '%s: no %s/__init__.py under src/%s' % (
            package, package, package)
        assert len(modules) >= 3, (package, modules)
        assert any(imports for m, (pkg, imports, _, _) in scan.items() if pkg == package)
    # the edges the other tests judge include ones known to exist
    edges = {(m, i) for _, m, i in _edges()}
    assert ('roofbolter_plant.params', 'roofbolter_ros.yamlio') in edges
    assert ('roofbolter_control.controller_node', 'rclpy') in edges


def test_every_package_imports_only_what_the_graph_allows():
    bad = []
    for package, module, imported in _edges():
        top = imported.split('.')[0]
        if top.startswith('roofbolter_') and top != package and top not in ALLOWED[package]:
            bad.append('%s imports %s' % (module, imported))
    assert bad == []


@pytest.mark.parametrize('package', sorted(CORE_LIMITS))
def test_cores_import_only_the_shared_pure_modules(package):
    allowed = CORE_LIMITS[package]
    limited = {'roofbolter_ros'} if package == 'roofbolter_study' else None
    bad = []
    for pkg, module, imported in _edges():
        if pkg != package or _is_node(package, module):
            continue
        top = imported.split('.')[0]
        if limited is not None and top not in limited:
            continue
        if top.startswith('roofbolter_') and top != package:
            real = _real_module(imported)
            if real is not None and real not in allowed and real != top:
                bad.append('%s imports %s' % (module, real))
            elif real == top and imported == top:
                bad.append('%s imports the package %s' % (module, top))
    assert bad == []


@pytest.mark.parametrize('package', ['roofbolter_plant', 'roofbolter_control',
                                     'roofbolter_study'])
def test_cores_are_ros_free(package):
    bad = sorted({'%s imports %s' % (module, imported)
                  for pkg, module, imported in _edges()
                  if pkg == package and not _is_node(package, module)
                  and imported.split('.')[0] in ROS_MODULES})
    assert bad == []


#: Modules of ROS packages that must import no ROS module (docs/architecture.md, the
#: Architecture table).
PURE = ('roofbolter_ros', 'roofbolter_ros.names', 'roofbolter_ros.yamlio',
        'roofbolter_analysis.bag', 'roofbolter_analysis.writer', 'roofbolter_analysis.bag_repair',
        'roofbolter_analysis.metadata', 'roofbolter_analysis.loss', 'roofbolter_analysis.scoring',
        'roofbolter_analysis.plots')


def test_the_shared_pure_modules_are_ros_free():
    bad = sorted({'%s imports %s' % (module, imported)
                  for _, module, imported in _edges()
                  if module in PURE and imported.split('.')[0] in ROS_MODULES})
    assert bad == []


def test_only_the_listed_modules_import_by_computed_name():
    dynamic = {module: calls for module, (_, _, calls, _) in _scan().items() if calls}
    assert set(dynamic) == set(DYNAMIC_IMPORTS), dynamic


def test_a_file_of_another_package_is_found_only_where_declared():
    bad = []
    for module, (package, _, _, literals) in _scan().items():
        for named in sorted(literals - DATA_DEPENDENCIES.get(module, set())):
            bad.append('%s names the package %s (a data dependency: declare it in '
                       'DATA_DEPENDENCIES or ask the package for it)' % (module, named))
        for named in literals:
            if named not in ALLOWED[package]:
                bad.append('%s depends on %s by name, outside the graph' % (module, named))
    assert bad == []


def _declared(package):
    root = ET.parse(SRC / package / 'package.xml').getroot()
    tags = ('depend', 'exec_depend', 'build_export_depend')
    return {el.text.strip() for tag in tags for el in root.iter(tag)}


@pytest.mark.parametrize('package', PACKAGES)
def test_every_imported_roofbolter_package_is_declared_in_package_xml(package):
    imported = {imported.split('.')[0] for pkg, _, imported in _edges() if pkg == package}
    named = set().union(*(lit for pkg, _, _, lit in _scan().values() if pkg == package))
    ours = {name for name in imported | named if name.startswith('roofbolter_')
            and name != package}
    assert ours - _declared(package) == set()


@pytest.mark.parametrize('package', PACKAGES)
def test_every_third_party_import_is_declared_with_its_rosdep_key(package):
    tops = {imported.split('.')[0] for pkg, _, imported in _edges() if pkg == package}
    tops -= set(sys.stdlib_module_names) | set(OURS) | {'__future__'}
    unknown = sorted(t for t in tops if t not in THIRD_PARTY and t not in ROS_PACKAGES)
    assert unknown == [], 'imports without a rosdep key in THIRD_PARTY: %s' % unknown
    keys = {THIRD_PARTY.get(t, t) for t in tops}
    assert sorted(keys - _declared(package)) == []


def _pip_only_comment_names(package):
    """Return the rosdep keys whose <exec_depend> is preceded by a comment naming PyPI."""
    text = (SRC / package / 'package.xml').read_text(encoding='utf-8')
    keys = set()
    for comment, key in re.findall(r'<!--(.*?)-->\s*<exec_depend>([^<]+)</exec_depend>', text,
                                   re.S):
        if 'PyPI' in comment:
            keys.add(key.strip())
    return keys


@pytest.mark.parametrize('package', PACKAGES)
def test_pip_only_dependencies_name_their_pypi_package(package):
    declared = _declared(package)
    pip_only = {key for key in declared if key.endswith('-pip')}
    assert pip_only - _pip_only_comment_names(package) == set()


def _cycles(graph):
    """Return the strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on, cycles = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return cycles


def _module_graph(edges):
    graph = {}
    for _, module, imported in edges:
        real = _real_module(imported)
        # an edge to a package is an edge to its __init__ (named like the package)
        if real is not None and real != module:
            graph.setdefault(module, set()).add(real)
    return graph


def test_no_import_cycles_between_modules():
    assert _cycles(_module_graph(_edges())) == []


# --- the checks themselves: each blind spot of the old scan is seen ----------------------

def test_the_parser_sees_a_computed_import_and_a_literal_one():
    imports, dynamic, _ = _parse('roofbolter_ros', 'roofbolter_ros.x', False, (
        'import importlib\n'
        'def f(name):\n'
        '    importlib.import_module(name)\n'
        '    importlib.import_module("roofbolter_study.batch")\n'
        '    __import__(f"{name}.msg")\n'))
    assert 'roofbolter_study.batch' in imports
    assert len(dynamic) == 2


def test_the_parser_sees_a_package_named_in_a_path_but_not_in_a_docstring():
    _, _, literals = _parse('roofbolter_ros', 'roofbolter_ros.x', False, (
        '"""Finds roofbolter_plant files."""\n'
        'import os\n'
        'def f(src):\n'
        '    """roofbolter_study in a docstring is prose."""\n'
        '    return os.path.join(src, "roofbolter_plant", "config")\n'
        'NAME = "roofbolter_ros"\n'))
    assert literals == {'roofbolter_plant'}


def test_a_cycle_through_a_package_init_is_a_cycle():
    edges = [('roofbolter_control', 'roofbolter_control', 'roofbolter_control.factory'),
             ('roofbolter_control', 'roofbolter_control.factory', 'roofbolter_control')]
    assert _cycles(_module_graph(edges)) == [['roofbolter_control',
                                              'roofbolter_control.factory']]


def test_the_graph_the_test_checks_is_the_one_the_readme_shows():
    # README's reference parts live in docs/; the Architecture table is in docs/architecture.md
    text = (ROOT / 'docs' / 'architecture.md').read_text(encoding='utf-8')
    for package, allowed in ALLOWED.items():
        line = next((ln for ln in text.splitlines() if ln.startswith('| `%s`' % package)), None)
        assert line is not None, package
        listed = set(re.findall(r'`(roofbolter_\w+)`', line.split('|')[2]))
        assert listed == allowed, (package, listed)
