"""The README's "Drive the cell from Python" example runs as a plain script: one episode
through belt_client on the real graph (truth seed 7301, which no other test uses), the sim's
verdict printed, exit code 0, and no node left running."""

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from test_cells import processes_writing_into

ROOT = Path(__file__).resolve().parents[1]
SECTION = '### Drive the cell from Python'


def readme_example() -> str:
    """The Python code block of the README's section."""
    text = (ROOT / 'README.md').read_text()
    section = text[text.index(SECTION):]
    section = section[:section.index('\n#', len(SECTION))]
    blocks = re.findall(r'```python\n(.*?)```', section, re.S)
    assert len(blocks) == 1, f'{SECTION}: expected one python block, found {len(blocks)}'
    return blocks[0]


@pytest.mark.timeout(600)
def test_the_readme_example_runs_one_episode_from_a_plain_script(tmp_path):
    script = tmp_path / 'drive_the_cell.py'
    code = readme_example()
    assert 'SEED = 7301' in code
    script.write_text(code)
    # Its run directory (tempfile.mkdtemp) under tmp_path.
    done = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=540, cwd=tmp_path, env={**os.environ, 'TMPDIR': str(tmp_path)})
    output = done.stdout + done.stderr
    assert done.returncode == 0, output[-4000:]
    verdict = re.search(r'^seed 7301: followed (\d+\.\d+) s of path; (seated|not seated), '
                        r'peak tension (\d+\.\d+) N$', done.stdout, re.M)
    assert verdict, output[-4000:]
    # A real path (the task's seating motion lasts seconds) and a belt under tension.
    assert float(verdict[1]) > 1.0 and float(verdict[3]) > 0.0, verdict[0]
    [logs] = tmp_path.glob('cell_*/logs')
    assert {path.stem for path in logs.glob('*.log')} == {
        'sim', 'hybrid_controller', 'simulated_operator', 'recorder', 'planner'}
    assert processes_writing_into(logs) == []  # the graph stopped with the script
    print(verdict[0])
