"""The packages' dependencies point one way: what a package's code imports of the workspace is
what its package.xml declares, and the declared graph has the layers of the README (the
description at the bottom, the simulator depending on nothing above the shared library, the
cell's client on nothing above it either (it drives a graph started elsewhere), the experiment
alone depending on everything)."""

import ast
import xml.etree.ElementTree as ElementTree
from pathlib import Path

SOURCE = Path(__file__).resolve().parents[1] / 'ros2_ws' / 'src'
PACKAGES = sorted(path.parent.name for path in SOURCE.glob('*/package.xml'))


def declared(package: str, tags=('exec_depend', 'depend')) -> set[str]:
    root = ElementTree.parse(SOURCE / package / 'package.xml').getroot()
    return {element.text for tag in tags for element in root.iter(tag)} & set(PACKAGES)


def imported(package: str, folder: str) -> set[str]:
    names = set()
    for path in (SOURCE / package / folder).rglob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                names.add(node.module.split('.')[0])
            elif isinstance(node, ast.Import):
                names.update(alias.name.split('.')[0] for alias in node.names)
    return (names & set(PACKAGES)) - {package}


def test_every_workspace_import_is_a_declared_dependency():
    for package in PACKAGES:
        assert imported(package, package) <= declared(package), package
        tests = SOURCE / package / 'test'
        if tests.is_dir():
            allowed = declared(package) | declared(package, ('test_depend',))
            assert imported(package, 'test') <= allowed, f'{package}/test'


def test_the_layers():
    nodes = {'sim_bridge', 'belt_planner', 'hybrid_controller', 'demo_recorder', 'bc_policy'}
    assert declared('belt_description') == set()
    assert declared('belt_common') == {'belt_description'}
    assert declared('sim_bridge') == {'belt_description', 'belt_common'}
    for package in nodes:
        assert declared(package) <= {'belt_description', 'belt_common'}, package
    assert declared('belt_bringup') == {'belt_description', 'belt_common'} | nodes
    # The client connects to a running graph: it starts none (belt_bringup does) and knows
    # the nodes by the names of their topics, services and parameters alone.
    assert declared('belt_client') == {'belt_description', 'belt_common'}
    assert {p for p in PACKAGES if 'belt_client' in declared(p)} == {'belt_experiment'}
    assert declared('belt_experiment') == set(PACKAGES) - {'belt_experiment'}
    # The experiment is the only package everything else leaves alone.
    assert all('belt_experiment' not in declared(p) for p in PACKAGES)
