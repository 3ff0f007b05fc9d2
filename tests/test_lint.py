"""The workspace passes its linter (ruff with the checked-in ruff.toml: pycodestyle, pyflakes,
import order, bugbear, pyupgrade, pep8 naming, module docstrings), as ament_flake8's test does
for a ROS package."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_workspace_is_lint_clean():
    result = subprocess.run([sys.executable, '-m', 'ruff', 'check', '--no-cache',
                             '--output-format', 'concise', str(ROOT)],
                            capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
