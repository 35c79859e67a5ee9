"""The package dependency graph of README's ARCHITECTURE section, checked by parsing imports.

Every ``import`` and ``from ... import`` in the packages' Python modules (function-level ones
included: a lazy import is still a dependency) is read with :mod:`ast`; nothing is imported.
"""

import ast
from pathlib import Path
import re
import xml.etree.ElementTree as ET

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'
PACKAGES = ('roofbolter_ros', 'roofbolter_plant', 'roofbolter_control', 'roofbolter_study',
            'roofbolter_analysis')

#: The ROS-glue modules: the only ones of a package that may import rclpy.
NODE_MODULES = {
    'roofbolter_plant': {'plant_node'},
    'roofbolter_control': {'controller_node', 'param_descriptors'},
}

#: package -> the roofbolter packages its modules may import (README, ARCHITECTURE).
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

#: Modules that import no ROS package at all (rclpy, rosidl messages) in any package.
ROS_MODULES = ('rclpy', 'rosidl_runtime_py', 'roofbolter_msgs', 'rosgraph_msgs',
               'builtin_interfaces', 'rcl_interfaces', 'lifecycle_msgs', 'std_msgs',
               'diagnostic_msgs')


def _modules(package):
    base = SRC / package / package
    return sorted(p for p in base.rglob('*.py'))


def _module_name(package, path):
    rel = path.relative_to(SRC / package).with_suffix('')
    parts = list(rel.parts)
    if parts[-1] == '__init__':
        parts = parts[:-1]
    return '.'.join(parts)


def _imports(package, path):
    """Yield the absolute names of every module imported by ``path``."""
    tree = ast.parse(path.read_text(encoding='utf-8'), str(path))
    own = _module_name(package, path)
    pkg_parts = own.split('.') if path.name == '__init__.py' else own.split('.')[:-1]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg_parts[:len(pkg_parts) - node.level + 1]
                mod = '.'.join(base + ([node.module] if node.module else []))
            else:
                mod = node.module
            subs = ['%s.%s' % (mod, alias.name) for alias in node.names]
            modules = [name for name in subs if _real_module(name) == name]
            if modules:                         # from pkg import module
                yield from modules
            if len(modules) < len(subs):        # from module import name
                yield mod


def _edges():
    for package in PACKAGES:
        for path in _modules(package):
            name = _module_name(package, path)
            for imported in set(_imports(package, path)):
                yield package, name, imported


def _is_node(package, module):
    return module.split('.')[-1] in NODE_MODULES.get(package, ())


def _real_module(name):
    """Return ``name`` if it is a module file of ours, else its parent chain's first module."""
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


#: Modules of ROS packages that must import no ROS module (the README's Architecture table).
PURE = ('roofbolter_ros', 'roofbolter_ros.names', 'roofbolter_ros.yamlio',
        'roofbolter_analysis.bag', 'roofbolter_analysis.writer', 'roofbolter_analysis.recovery',
        'roofbolter_analysis.metadata', 'roofbolter_analysis.loss', 'roofbolter_analysis.scoring',
        'roofbolter_analysis.plots')


def test_the_shared_pure_modules_are_ros_free():
    pure = PURE
    bad = sorted({'%s imports %s' % (module, imported)
                  for _, module, imported in _edges()
                  if module in pure and imported.split('.')[0] in ROS_MODULES})
    assert bad == []


def _declared(package):
    root = ET.parse(SRC / package / 'package.xml').getroot()
    tags = ('depend', 'exec_depend', 'build_export_depend')
    return {el.text.strip() for tag in tags for el in root.iter(tag)}


@pytest.mark.parametrize('package', PACKAGES)
def test_every_imported_roofbolter_package_is_declared_in_package_xml(package):
    imported = {imported.split('.')[0] for pkg, _, imported in _edges() if pkg == package}
    ours = {name for name in imported if name.startswith('roofbolter_') and name != package}
    assert ours - _declared(package) == set()


def test_no_import_cycles_between_modules():
    graph = {}
    for package, module, imported in _edges():
        real = _real_module(imported)
        if real is not None and real != module and real not in PACKAGES:
            graph.setdefault(module, set()).add(real)
    # Tarjan's strongly connected components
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
    assert cycles == []


def test_the_graph_the_test_checks_is_the_one_the_readme_shows():
    text = (ROOT / 'README.md').read_text(encoding='utf-8')
    for package, allowed in ALLOWED.items():
        line = next((ln for ln in text.splitlines() if ln.startswith('| `%s`' % package)), None)
        assert line is not None, package
        listed = set(re.findall(r'`(roofbolter_\w+)`', line.split('|')[2]))
        assert listed == allowed, (package, listed)
