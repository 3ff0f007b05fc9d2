"""The experiment's results: `summary.json` and `report.html` with pictures (no rclpy).

Episodes are read back from their bags with `rosbags` (independently of the recorder's own
reader): the tool path (`/hybrid_controller/tool_pose`), the reference it followed
(`/experiment/reference`) and the belt tension (`/sim/belt_state`, z = tension).
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import matplotlib

matplotlib.use('Agg')  # files only: no display on the machines this runs on
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from bc_policy.metrics import compare  # noqa: E402

# Conditions every held-out instance is run under, in the table's order.
CONDITIONS = ('offline', 'human', 'bc_human', 'bc_virtual')
COLOURS = {'offline': 'black', 'human': 'tab:green', 'bc_human': 'tab:orange',
           'bc_virtual': 'tab:blue'}
TOOL_POSE_TOPIC = '/hybrid_controller/tool_pose'
REFERENCE_TOPIC = '/experiment/reference'
BELT_STATE_TOPIC = '/sim/belt_state'
_typestore = get_typestore(Stores.ROS2_JAZZY)


def condition_labels(sizes) -> dict[str, str]:
    human, virtual = sizes.demonstrations, sizes.virtual_demonstrations
    return {'offline': '(a) offline path alone',
            'human': '(b) human-corrected',
            'bc_human': f'(c) BC on {human} human',
            'bc_virtual': f'(d) BC on {virtual} virtual + {human} human'}


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def read_episode_bag(bag: Path) -> dict[str, np.ndarray]:
    """Tool path, reference and tension of one episode bag (times in s of sim time)."""
    tool_t, tool_p, tension_t, tension, reference = [], [], [], [], np.zeros((0, 3))
    with AnyReader([Path(bag)], default_typestore=_typestore) as reader:
        connections = [c for c in reader.connections
                       if c.topic in (TOOL_POSE_TOPIC, REFERENCE_TOPIC, BELT_STATE_TOPIC)]
        for connection, _, raw in reader.messages(connections=connections):
            message = reader.deserialize(raw, connection.msgtype)
            if connection.topic == TOOL_POSE_TOPIC:
                p = message.pose.position
                tool_t.append(_seconds(message.header.stamp))
                tool_p.append((p.x, p.y, p.z))
            elif connection.topic == BELT_STATE_TOPIC:
                tension_t.append(_seconds(message.header.stamp))
                tension.append(message.vector.z)
            else:
                reference = np.array([(pose.pose.position.x, pose.pose.position.y,
                                       pose.pose.position.z) for pose in message.poses])
    return {'tool_t': np.array(tool_t), 'tool_position': np.array(tool_p).reshape(-1, 3),
            'tension_t': np.array(tension_t), 'tension': np.array(tension),
            'reference': reference}


def _load_episodes(run_dir: Path) -> dict[str, dict]:
    return {path.stem: json.loads(path.read_text())
            for path in sorted((run_dir / 'episodes').glob('*.json'))}


def _row(label: str, condition: str, episodes: list[dict], tension_upper: float) -> dict:
    peaks = np.array([e['peak_tension_n'] for e in episodes], dtype=float)
    successes = [e for e in episodes if e['success']]
    return {'condition': label, 'key': condition, 'episodes': len(episodes),
            'successes': len(successes),
            'success_rate': len(successes) / len(episodes) if episodes else float('nan'),
            'peak_tension_mean_n': float(np.nanmean(peaks)) if len(peaks) else float('nan'),
            'peak_tension_max_n': float(np.nanmax(peaks)) if len(peaks) else float('nan'),
            'successful_within_force_band': sum(e['peak_tension_n'] <= tension_upper
                                                for e in successes)}


def summarise(run_dir: Path, record: dict, config, mode: str) -> tuple[dict, dict]:
    """(summary, traces per episode id): the table, the path metrics, the stage times."""
    sizes = config.sizes[mode]
    labels = condition_labels(sizes)
    episodes = _load_episodes(run_dir)
    band = tuple(record['stages']['offline_paths']['artefacts']['force_band_n'])
    traces = {name: read_episode_bag(Path(e['bag'])) for name, e in episodes.items()}
    table = [_row(labels[c], c, [e for e in episodes.values() if e['condition'] == c], band[1])
             for c in CONDITIONS]
    demonstrations = [e for e in episodes.values() if e['condition'] == 'demonstration']
    table.insert(0, _row(f'training demonstrations ({len(demonstrations)}, human-corrected)',
                         'demonstration', demonstrations, band[1]))
    metrics: dict[str, list[dict]] = {c: [] for c in ('offline', 'bc_human', 'bc_virtual')}
    for i in range(sizes.held_out):
        human = traces.get(f'held_out_{i:02d}_human')
        for condition in metrics:
            other = traces.get(f'held_out_{i:02d}_{condition}')
            if human is None or other is None or len(other['tool_position']) < 2:
                continue
            metrics[condition].append(compare(other['tool_position'], human['tool_position']))
    path_metrics = {labels[c]: {key: float(np.mean([m[key] for m in rows]))
                                for key in ('rmse_mm', 'dtw_mm_per_point', 'frechet_mm')}
                    for c, rows in metrics.items() if rows}
    summary = {
        'mode': mode, 'sizes': vars(sizes), 'force_band_n': band,
        'hunt_crossley': record['stages']['identify']['artefacts']['hunt_crossley'],
        'table': table,
        'path_metrics_against_held_out_human': path_metrics,
        'stage_seconds': {stage: entry['seconds'] for stage, entry in record['stages'].items()},
        'episodes': {name: {key: e[key] for key in ('condition', 'seed', 'path_index',
                                                    'success', 'outcome', 'peak_tension_n',
                                                    'wall_time_s', 'bag')}
                     for name, e in episodes.items()},
    }
    return summary, traces


def _pulley_circles(board) -> list[np.ndarray]:
    circles = []
    angles = np.linspace(0.0, 2.0 * np.pi, 100)
    for name, pulley in board.pulleys.items():
        base_T_pulley = board.base_T_pulley(name)
        radius = pulley.pitch_diameter / 2.0
        local = np.stack([radius * np.cos(angles), radius * np.sin(angles),
                          np.zeros_like(angles), np.ones_like(angles)])
        circles.append((base_T_pulley @ local)[:3].T)
    return circles


def _plot_paths(traces: dict, instance: int, labels: dict, board, path: Path) -> None:
    figure = plt.figure(figsize=(8, 6))
    axes = figure.add_subplot(projection='3d')
    for circle in _pulley_circles(board):
        axes.plot(*circle.T, color='0.4', linewidth=2)
    offline = traces.get(f'held_out_{instance:02d}_offline')
    if offline is not None and len(offline['reference']):
        axes.plot(*offline['reference'].T, ':', color=COLOURS['offline'],
                  label='offline path (planned)')
    for condition in CONDITIONS:
        trace = traces.get(f'held_out_{instance:02d}_{condition}')
        if trace is not None and len(trace['tool_position']):
            axes.plot(*trace['tool_position'].T, color=COLOURS[condition],
                      label=labels[condition] + ' (executed)')
    axes.set_xlabel('x (m)')
    axes.set_ylabel('y (m)')
    axes.set_zlabel('z (m)')
    axes.set_title(f'gripper paths around the pulleys, held-out instance {instance}')
    axes.legend(loc='upper left', fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def _plot_tension(traces: dict, instance: int, labels: dict, band, limit: float,
                  path: Path) -> None:
    figure, axes = plt.subplots(figsize=(8, 4))
    for condition in CONDITIONS:
        trace = traces.get(f'held_out_{instance:02d}_{condition}')
        if trace is not None and len(trace['tension']):
            axes.plot(trace['tension_t'] - trace['tension_t'][0], trace['tension'],
                      color=COLOURS[condition], label=labels[condition], linewidth=1)
    axes.axhspan(band[0], band[1], color='tab:green', alpha=0.1, label='planner force band')
    axes.axhline(limit, color='tab:red', linestyle='--', label='belt tension limit')
    axes.set_xlabel('episode time (s, sim)')
    axes.set_ylabel('belt tension (N)')
    axes.set_title(f'belt tension, held-out instance {instance}')
    axes.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


def _html(summary: dict, figures: list[str]) -> str:
    def cell(value) -> str:
        return f'{value:.2f}' if isinstance(value, float) else html.escape(str(value))
    columns = ('condition', 'episodes', 'successes', 'success_rate', 'peak_tension_mean_n',
               'peak_tension_max_n', 'successful_within_force_band')
    rows = ''.join('<tr>' + ''.join(f'<td>{cell(row[c])}</td>' for c in columns) + '</tr>'
                   for row in summary['table'])
    metrics = ''.join(f'<tr><td>{html.escape(name)}</td>'
                      + ''.join(f'<td>{value:.2f}</td>' for value in values.values()) + '</tr>'
                      for name, values in summary['path_metrics_against_held_out_human'].items())
    stages = ''.join(f'<tr><td>{html.escape(stage)}</td><td>{seconds:.1f}</td></tr>'
                     for stage, seconds in summary['stage_seconds'].items())
    images = ''.join(f'<p><img src="{name}" alt="{name}"></p>' for name in figures)
    return f"""<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>Belt assembly experiment ({summary['mode']})</title>
<style>body{{font-family:sans-serif;max-width:960px;margin:auto}}
table{{border-collapse:collapse}}td,th{{border:1px solid #999;padding:3px 8px}}</style>
</head><body>
<h1>Belt assembly by imitation learning: simulated experiment ({summary['mode']})</h1>
<p>Sizes: {html.escape(json.dumps(summary['sizes']))}. Force band of the planner:
{summary['force_band_n'][0]:.1f}-{summary['force_band_n'][1]:.1f} N. Identified belt model:
{html.escape(json.dumps(summary['hunt_crossley']))}.</p>
<h2>Success and peak belt tension (held-out instances)</h2>
<table><tr>{''.join(f'<th>{c}</th>' for c in columns)}</tr>{rows}</table>
<h2>Executed paths against the held-out human demonstrations (mm)</h2>
<table><tr><th>paths</th><th>RMSE</th><th>DTW per point</th><th>Fréchet</th></tr>{metrics}
</table>
<h2>Pictures</h2>{images}
<h2>Time per stage (s)</h2><table>{stages}</table>
</body></html>
"""


def write_report(run_dir: Path, record: dict, config, mode: str, board) -> dict:
    """Write summary.json, report.html and the figures; returns the summary."""
    summary, traces = summarise(run_dir, record, config, mode)
    labels = condition_labels(config.sizes[mode])
    figures = ['paths_3d.png', 'tension.png']
    episodes = _load_episodes(run_dir)
    limit = next((e['metrics'].get('tension_limit_n', float('nan')) for e in episodes.values()),
                 float('nan'))
    _plot_paths(traces, 0, labels, board, run_dir / figures[0])
    _plot_tension(traces, 0, labels, summary['force_band_n'], limit, run_dir / figures[1])
    (run_dir / 'summary.json').write_text(json.dumps(summary, indent=2))
    (run_dir / 'report.html').write_text(_html(summary, figures))
    return summary
