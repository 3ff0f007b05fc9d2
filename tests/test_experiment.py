"""The end-to-end experiment: its config, and the quick mode run through the real graph,
with a node killed mid-run and the run resumed."""

import html
import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader

from belt_common.process_graph import executable_path
from belt_description.config import ConfigError
from belt_description.task_board import load_task_board
from belt_experiment.config import default_config_path, load_experiment_config
from belt_experiment.results import CONDITIONS, CORRECTION_TOPIC, read_episode_bag

TABLE_ROWS = {'demonstration', *CONDITIONS}


def _write_config(tmp_path, edit) -> Path:
    data = yaml.safe_load(default_config_path().read_text())
    edit(data)
    path = tmp_path / 'experiment.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize('edit, problem', [
    (lambda d: d['sizes']['quick'].update(demonstrations=20), 'need as many offline paths'),
    (lambda d: d['sizes']['full'].update(held_out=0), 'held_out'),
    (lambda d: d.update(cell_parameters='no_such_cell.yaml'), 'no_such_cell.yaml: no such file'),
    (lambda d: d['episode'].update(settle_afterr=1.0), 'unknown key'),
    (lambda d: d['seeds'].update(held_out=-1), 'seeds.held_out'),
])
def test_bad_experiment_configs_are_refused_naming_the_key(tmp_path, edit, problem):
    with pytest.raises(ConfigError, match=re.escape(problem)):
        load_experiment_config(_write_config(tmp_path, edit))


PAGE_CHECK = """<script>window.addEventListener('load', () => {
  const images = [...document.images];
  const tables = [...document.querySelectorAll('table')];
  document.title = JSON.stringify({
    overflow_px: document.documentElement.scrollWidth - window.innerWidth,
    tables: tables.length,
    wide_tables: tables.filter(t => t.scrollWidth > t.parentElement.clientWidth).length,
    images: images.length,
    broken_images: images.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.src),
    first_text: document.body.innerText.trim().slice(0, 60)});
});</script>"""


def rendered(report: Path) -> dict:
    """What headless Chromium (Debian's package) makes of the page at 1280 x 900: how far it
    overflows the window, its tables and pictures."""
    probe = report.with_name('report_probe.html')
    probe.write_text(report.read_text().replace('</body>', PAGE_CHECK + '</body>'))
    try:
        done = subprocess.run(
            ['chromium', '--headless', '--no-sandbox', '--disable-gpu', '--no-first-run',
             '--disable-background-networking', '--disable-component-update', '--disable-sync',
             f'--user-data-dir={report.parent / "chromium_profile"}', '--window-size=1280,900',
             '--virtual-time-budget=10000', '--dump-dom', probe.as_uri()],
            capture_output=True, text=True, timeout=120)
    finally:
        probe.unlink()
    title = re.search(r'<title>(.*?)</title>', done.stdout, re.S)
    assert done.returncode == 0 and title, done.stderr[-2000:]
    return json.loads(html.unescape(title[1]))


def _mcap_counts(bag: Path) -> dict[str, int]:
    counts: dict[str, int] = {}
    for mcap_file in bag.glob('*.mcap'):
        with open(mcap_file, 'rb') as stream:
            for _, channel, _ in make_reader(stream).iter_messages():
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
    return counts


def _start_quick_run(output_dir: Path) -> subprocess.Popen:
    # One cell: the node killed below is the one running the episodes.
    return subprocess.Popen([str(executable_path('belt_experiment', 'experiment')), '--mode',
                             'quick', '--cells', '1', '--output-dir', str(output_dir)],
                            stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


@pytest.mark.timeout(1500)
def test_quick_run_end_to_end_survives_a_killed_node_and_resumes(tmp_path):
    output_dir = tmp_path / 'run'
    # Run 1: kill the simulator once the first demonstration is recorded.
    first = _start_quick_run(output_dir)
    lines, pids = [], {}
    for line in first.stdout:
        lines.append(line)
        if 'graph up:' in line:
            pids = {name: int(pid) for name, pid in re.findall(r"'(\w+)': (\d+)", line)}
        if 'demonstrations 1/' in line:
            os.kill(pids['sim'], signal.SIGKILL)
            break
    rest, _ = first.communicate(timeout=120)
    output = ''.join(lines) + rest
    assert first.returncode == 1, output
    assert re.search(r"stage 'demonstrations' failed: cell 0: node sim was killed by signal 9",
                     output), \
        output
    first_episode = output_dir / 'episodes' / 'demonstration_00.json'
    recorded_before = first_episode.stat().st_mtime
    bags_before = sorted(p for p in (output_dir / 'bags').rglob('*.mcap'))

    # Run 2: the same command resumes: finished stages and episodes are not redone.
    started = time.monotonic()
    second = _start_quick_run(output_dir)
    output, _ = second.communicate(timeout=1200)
    assert second.returncode == 0, output
    for stage in ('identify', 'offline_paths'):
        assert f'{stage}: done in an earlier run, skipped' in output
    assert first_episode.stat().st_mtime == recorded_before
    assert 'demonstration_00' not in output
    # Nothing recorded is lost: every bag of run 1 is still there, the interrupted one too.
    assert all(bag.exists() for bag in bags_before)
    print(f'resumed run: {time.monotonic() - started:.0f} s')

    summary = json.loads((output_dir / 'summary.json').read_text())
    assert {row['key'] for row in summary['table']} == TABLE_ROWS
    run = json.loads((output_dir / 'run.json').read_text())
    assert all(run['stages'][stage]['status'] == 'done' for stage in
               ('identify', 'offline_paths', 'demonstrations', 'train', 'evaluate', 'report'))
    for artefact in ('report.html', 'success_rates.png', 'paths_3d.png', 'paths_top.png',
                     'tension.png', 'dataset/index.json', 'policies/bc_human.safetensors',
                     'policies/bc_virtual.safetensors',
                     'policies/bc_virtual_position.safetensors',
                     'identify/planner_parameters.yaml'):
        assert (output_dir / artefact).stat().st_size > 0, artefact
    sizes = summary['sizes']
    assert len(summary['episodes']) == sizes['demonstrations'] + 5 * sizes['held_out']
    assert summary['seeds']['held_out'] == [1001]
    # Every episode's bag complete, on sim time over its whole episode.
    recording = summary['recording']
    assert recording['incomplete'] == 0 and recording['lost_messages'] == 0, recording
    assert recording['spanning_their_episode'] == recording['episodes'], recording
    # Each policy says what it learnt from: demonstrations of this run, none held out.
    for policy in summary['policies'].values():
        assert policy['trained_on'] and set(policy['trained_on']) <= set(
            run['stages']['demonstrations']['artefacts']['episodes'])
        assert policy['pulley'] == 'measured'
    # Each demonstration recorded its target pulley where the instance really had it.
    board = load_task_board()
    index = json.loads((output_dir / 'dataset' / 'index.json').read_text())
    for entry in index['episodes']:
        record = json.loads((output_dir / 'episodes'
                             / f'{Path(entry["bag"]).parent.name}.json').read_text())
        true_pulley = board.with_target_offset(np.array(record['truth']['target_offset_m']))
        with np.load(output_dir / 'dataset' / entry['file']) as arrays:
            np.testing.assert_allclose(arrays['target_pulley_position'],
                                       true_pulley.base_T_pulley(board.target)[:3, 3],
                                       atol=1e-12)
    # The policies' episodes were served for the instance's measured pulley.
    for name in summary['episodes']:
        record = json.loads((output_dir / 'episodes' / f'{name}.json').read_text())
        assert record['goal'] == ('measured' if record['policy'] else 'nominal'), name
    for row in summary['table']:
        low, high = row['success_rate_ci95']
        assert 0.0 <= low <= row['success_rate'] <= high <= 1.0, row
    for name, episode in summary['episodes'].items():
        # Every episode bag reads back with the mcap library (not the recorder's reader):
        # 500 Hz state and a tension trace over the whole episode.
        counts = _mcap_counts(Path(episode['bag']))
        assert counts.get('/joint_states', 0) > 1000, (name, counts)
        assert counts.get('/sim/belt_state', 0) > 1000, (name, counts)
        if not episode['outcome'].startswith('refused'):
            assert counts.get('/experiment/reference', 0) >= 1, (name, counts)
        if episode['success']:
            # The tension recorded in the bag (read with rosbags) stayed under the belt's
            # limit the whole episode, independently of the evaluator's own peak figure.
            metrics = json.loads((output_dir / 'episodes' / f'{name}.json').read_text())
            traces = read_episode_bag(Path(episode['bag']))
            assert 0.0 <= traces['tension'].max() < metrics['metrics']['tension_limit_n'], name
            # The cell's read of the corrections alone: the same samples, and nothing else.
            corrections = read_episode_bag(Path(episode['bag']), (CORRECTION_TOPIC,))
            assert len(corrections['correction_ns']) == len(traces['correction_ns']) > 1000
            np.testing.assert_array_equal(corrections['correction'], traces['correction'])
            assert len(corrections['tension']) == len(corrections['tool_t']) == 0
    episodes_per_row = np.array([row['episodes'] for row in summary['table']])
    assert np.all(episodes_per_row >= 1)
    page = rendered(output_dir / 'report.html')
    assert page['overflow_px'] <= 0, page  # nothing wider than the window
    assert page['tables'] >= 6 and page['wide_tables'] == 0, page
    assert page['images'] == 4 and page['broken_images'] == [], page
    assert page['first_text'].startswith('Belt assembly by imitation learning'), page
