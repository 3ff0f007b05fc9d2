"""docker/Dockerfile installs the pinned dependency file scripts/setup.sh uses and builds
every workspace package (the image cannot be built here: no Docker engine)."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCKERFILE = (ROOT / 'docker' / 'Dockerfile').read_text()


def workspace_packages():
    return sorted(path.parent.name for path in (ROOT / 'ros2_ws' / 'src').glob('*/package.xml'))


def test_dockerfile_builds_on_the_official_jazzy_image():
    assert re.search(r'^FROM ros:jazzy', DOCKERFILE, re.MULTILINE)
    assert 'colcon build' in DOCKERFILE


def test_dockerfile_and_setup_install_the_same_pinned_file():
    setup = (ROOT / 'scripts' / 'setup.sh').read_text()
    assert 'COPY requirements/python.txt requirements/python.txt' in DOCKERFILE
    assert '-r requirements/python.txt' in DOCKERFILE
    assert '-r requirements/python.txt' in setup
    for line in (ROOT / 'requirements' / 'python.txt').read_text().splitlines():
        requirement = line.split('#')[0].strip()
        if requirement:
            assert re.fullmatch(r'[A-Za-z0-9_.\-]+==[0-9][A-Za-z0-9_.+\-]*', requirement), \
                f'{requirement!r} is not pinned'


def test_dockerfile_names_every_workspace_package():
    packages = workspace_packages()
    assert packages == ['bc_policy', 'belt_bringup', 'belt_client', 'belt_common',
                        'belt_description', 'belt_experiment', 'belt_planner', 'demo_recorder',
                        'hybrid_controller', 'sim_bridge']
    build_line = DOCKERFILE[DOCKERFILE.index('colcon build'):].split('\n\n')[0]
    for package in packages:
        assert package in build_line, f'{package} missing from the colcon build'
