"""The control core's layout: no rclpy, no plant package, no import cycles, small files."""

import ast
import os

import pytest

PKG = os.path.join(os.path.dirname(__file__), '..', 'roofbolter_control')
#: Modules of the package that are not the pure core: the node and its ROS descriptors, and the
#: in-process runners that move to roofbolter_study (issue 11).
NOT_CORE = ('controller_node', 'params_ros', 'batch', 'noise_sweep', 'deviations', 'reduced_loop',
            'bench')
#: The one module that reads YAML through the project's loader (-> roofbolter_ros.yamlio).
YAML = '_yaml'


def _modules():
    return sorted(f[:-3] for f in os.listdir(PKG) if f.endswith('.py') and f != '__init__.py')


def _imports(module):
    with open(os.path.join(PKG, module + '.py'), encoding='utf-8') as f:
        tree = ast.parse(f.read())
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            if node.module == 'roofbolter_control':
                names += ['roofbolter_control.' + a.name for a in node.names]
            else:
                names.append(node.module)
    return names


@pytest.mark.parametrize('module', [m for m in _modules() if m not in NOT_CORE])
def test_a_core_module_imports_no_rclpy_and_no_other_roofbolter_package(module):
    for name in _imports(module):
        top = name.split('.')[0]
        assert top not in ('rclpy', 'rcl_interfaces', 'roofbolter_msgs'), (module, name)
        if top.startswith('roofbolter_') and top != 'roofbolter_control':
            assert module == YAML and name == 'roofbolter_ros.yamlio', (module, name)


def test_the_core_modules_import_each_other_without_a_cycle():
    core = [m for m in _modules() if m not in NOT_CORE]
    graph = {m: {n.split('.')[1] for n in _imports(m)
                 if n.startswith('roofbolter_control.') and n.split('.')[1] in core}
             for m in core}
    done, path = set(), []

    def visit(m):
        assert m not in path, 'import cycle: %s' % ' -> '.join(path + [m])
        if m in done:
            return
        path.append(m)
        for n in sorted(graph[m]):
            visit(n)
        path.pop()
        done.add(m)
    for m in core:
        visit(m)
    assert 'presets' in graph['factory'] and 'registry' in graph['presets']
    assert 'factory' not in graph['presets'] and 'presets' not in graph['registry']


@pytest.mark.parametrize('module', _modules())
def test_every_module_of_the_core_has_fewer_than_600_lines(module):
    if module in NOT_CORE:
        pytest.skip('not the core')
    with open(os.path.join(PKG, module + '.py'), encoding='utf-8') as f:
        assert len(f.read().splitlines()) < 600, module


def test_the_package_ships_its_py_typed_marker():
    assert os.path.exists(os.path.join(PKG, 'py.typed'))
    with open(os.path.join(PKG, '..', 'setup.py'), encoding='utf-8') as f:
        assert "package_data={package_name: ['py.typed']}" in f.read()
