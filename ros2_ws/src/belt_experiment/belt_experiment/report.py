"""The experiment's report: `summary.json` and `report.html` with its pictures (no rclpy).

`report.html` is a page to read: the success rates with their 95 % Wilson intervals (a
table and a picture), the training demonstrations and what each policy was trained on,
path metrics, correction sizes, the paths and tension traces of every condition, the
identified belt model, the time per stage and every episode with its outcome, the reason
of a failure and a link to its bag. The figures are computed in `results.py`.
"""

from __future__ import annotations

import html
import json
import os
from pathlib import Path

import matplotlib

matplotlib.use('Agg')  # files only: no display on the machines this runs on
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from belt_experiment.results import failure_reason, summarise  # noqa: E402

COLOURS = {'demonstration': '0.5', 'offline': 'black', 'human': 'tab:green',
           'bc_human': 'tab:orange', 'bc_virtual': 'tab:blue',
           'bc_virtual_position': 'tab:purple'}
FIGURES = {'success_rates.png': 'Success rate per condition with its 95 % Wilson interval',
           'paths_3d.png': 'Gripper paths round the pulleys, first held-out instance',
           'paths_top.png': 'Gripper paths of every held-out instance, seen from above the '
                            'board, per condition',
           'tension.png': 'Belt tension of every held-out instance, per condition'}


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


def _plot_success_rates(table: list[dict], path: Path) -> None:
    figure, axes = plt.subplots(figsize=(8, 0.5 * len(table) + 1.2))
    for row_index, row in enumerate(reversed(table)):
        low, high = row['success_rate_ci95']
        rate = row['success_rate'] if row['episodes'] else 0.0
        axes.barh(row_index, rate, color=COLOURS.get(row['key'], 'tab:gray'), alpha=0.6)
        axes.errorbar(rate, row_index, xerr=[[max(rate - low, 0.0)], [max(high - rate, 0.0)]],
                      color='black', capsize=4)
        axes.text(1.02, row_index, f'{row["successes"]}/{row["episodes"]}', va='center')
    axes.set_yticks(range(len(table)), [row['condition'] for row in reversed(table)],
                    fontsize=8)
    axes.set_xlim(0.0, 1.0)
    axes.set_xlabel('success rate (bar) and its 95 % Wilson interval')
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


def _plot_paths_3d(traces: dict, ids: dict[str, list[str]], labels: dict, board,
                   path: Path) -> None:
    figure = plt.figure(figsize=(8, 6))
    axes = figure.add_subplot(projection='3d')
    for circle in _pulley_circles(board):
        axes.plot(*(circle.T * 1e3), color='0.4', linewidth=2)
    offline = traces.get(next(iter(ids.get('offline', [])), ''))
    if offline is not None and len(offline['reference']):
        axes.plot(*(offline['reference'].T * 1e3), ':', color='black',
                  label='offline path (planned)')
    for condition, episode_ids in ids.items():
        trace = traces.get(episode_ids[0]) if episode_ids else None
        if trace is not None and len(trace['tool_position']):
            axes.plot(*(trace['tool_position'].T * 1e3), color=COLOURS[condition],
                      label=labels[condition], linewidth=1)
    axes.set_xlabel('x (mm)')
    axes.set_ylabel('y (mm)')
    axes.set_zlabel('z (mm)')
    axes.legend(loc='upper left', fontsize=7)
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


def _small_multiples(ids: dict[str, list[str]], labels: dict, path: Path, draw) -> None:
    conditions = list(ids)
    columns = 3
    rows = -(-len(conditions) // columns)
    figure, grid = plt.subplots(rows, columns, figsize=(11, 3.4 * rows), squeeze=False)
    for axes, condition in zip(grid.flat, conditions):
        draw(axes, condition, ids[condition])
        axes.set_title(labels[condition], fontsize=9)
    for axes in list(grid.flat)[len(conditions):]:
        axes.set_visible(False)
    figure.tight_layout()
    figure.savefig(path, dpi=90)
    plt.close(figure)


def _plot_paths_top(traces: dict, ids: dict, labels: dict, board, path: Path) -> None:
    circles = _pulley_circles(board)
    target = board.base_T_pulley(board.target)[:3, 3] * 1e3
    reach = 45.0  # mm round the target pulley: where the seating happens

    def draw(axes, condition, episode_ids):
        for circle in circles:
            axes.plot(circle[:, 0] * 1e3, circle[:, 1] * 1e3, color='0.4')
        for episode_id in episode_ids:
            trace = traces.get(episode_id)
            if trace is not None and len(trace['tool_position']):
                p = trace['tool_position'] * 1e3
                axes.plot(p[:, 0], p[:, 1], color=COLOURS[condition], linewidth=0.8)
        axes.set_xlim(target[0] - reach, target[0] + reach)
        axes.set_ylim(target[1] - reach, target[1] + reach)
        axes.set_aspect('equal')
        axes.set_xlabel('x (mm)', fontsize=8)
        axes.set_ylabel('y (mm)', fontsize=8)
    _small_multiples(ids, labels, path, draw)


def _plot_tension(traces: dict, ids: dict, labels: dict, band, limit: float,
                  path: Path) -> None:
    def draw(axes, condition, episode_ids):
        for episode_id in episode_ids:
            trace = traces.get(episode_id)
            if trace is not None and len(trace['tension']):
                axes.plot(trace['tension_t'] - trace['tension_t'][0], trace['tension'],
                          color=COLOURS[condition], linewidth=0.7)
        axes.axhspan(band[0], band[1], color='tab:green', alpha=0.1)
        axes.axhline(limit, color='tab:red', linestyle='--', linewidth=1)
        axes.set_xlabel('episode time (s, sim)', fontsize=8)
        axes.set_ylabel('belt tension (N)', fontsize=8)
    _small_multiples(ids, labels, path, draw)


def _number(value, digits: int = 1) -> str:
    if value is None or (isinstance(value, float) and not np.isfinite(value)):
        return '–'
    return f'{value:.{digits}f}'


def _table(headers: list[str], rows: list[list[str]]) -> str:
    head = ''.join(f'<th>{html.escape(h)}</th>' for h in headers)
    body = ''.join('<tr>' + ''.join(f'<td>{cell}</td>' for cell in row) + '</tr>'
                   for row in rows)
    return f'<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>'


STYLE = """body{font-family:sans-serif;font-size:15px;line-height:1.4;max-width:1000px;
margin:1em auto;padding:0 1em;color:#222}
h1{font-size:1.5em}h2{font-size:1.2em;margin-top:1.6em}
table{border-collapse:collapse;width:100%;table-layout:auto;font-size:13px;margin:.5em 0}
th,td{border:1px solid #bbb;padding:3px 6px;text-align:right}
td{overflow-wrap:anywhere}
th{background:#f0f0f0;font-weight:600}td:first-child,th:first-child{text-align:left}
img{max-width:100%;height:auto}figure{margin:1em 0}figcaption{font-size:13px;color:#555}
.note{color:#555;font-size:13px}"""


def _html(summary: dict, run_dir: Path) -> str:
    table = summary['table']
    success_rows = [[html.escape(row['condition']), str(row['episodes']),
                     str(row['successes']), f'{100 * row["success_rate"]:.0f} %'
                     if row['episodes'] else '–',
                     f'{100 * row["success_rate_ci95"][0]:.0f}–'
                     f'{100 * row["success_rate_ci95"][1]:.0f} %',
                     _number(row['peak_tension_mean_n']), _number(row['peak_tension_max_n']),
                     str(row['successes_within_force_band'])] for row in table]
    labels = summary['labels']
    metric_rows = [[html.escape(labels[key]), str(values['instances']),
                    _number(values['rmse_mm']), _number(values['dtw_mm_per_point']),
                    _number(values['frechet_mm'])]
                   for key, values in summary['path_metrics_against_held_out_human'].items()]
    correction_rows = [[html.escape(labels[key]), str(values['episodes']),
                        _number(values['rms_mm_mean']), _number(values['largest_mm'])]
                       for key, values in summary['corrections'].items()]
    pulleys = {'measured': 'measured, each instance\'s', 'nominal': 'nominal (modelled)'}
    policy_rows = [[html.escape(name), html.escape(policy['state']),
                    pulleys[policy.get('pulley', 'nominal')],
                    str(policy['human_demonstrations']), str(policy['virtual_demonstrations']),
                    _number(policy['validation_rmse_mm']),
                    html.escape(', '.join(policy['trained_on']))]
                   for name, policy in summary['policies'].items()]
    model = summary['hunt_crossley']
    stage_rows = [[html.escape(stage), _number(seconds / 60.0)]
                  for stage, seconds in summary['stage_seconds'].items()]
    episode_rows = []
    for name, episode in summary['episodes'].items():
        bag = Path(episode['bag'])
        link = os.path.relpath(bag, run_dir) if bag.is_absolute() else str(bag)
        episode_rows.append([
            html.escape(name), html.escape(labels.get(episode['condition'],
                                                      episode['condition'])),
            str(episode['seed']), 'success' if episode['success'] else 'failure',
            html.escape(episode['failure_reason']), _number(episode['peak_tension_n']),
            f'<a href="{html.escape(link)}">bag</a>'])
    figures = ''.join(f'<figure><img src="{name}" alt="{html.escape(caption)}">'
                      f'<figcaption>{html.escape(caption)}</figcaption></figure>'
                      for name, caption in FIGURES.items())
    sizes, seeds = summary['sizes'], summary['seeds']
    held_out = seeds['held_out']
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>Belt assembly by imitation learning: simulated experiment ({summary['mode']})</title>
<style>{STYLE}</style></head><body>
<h1>Belt assembly by imitation learning: the simulated experiment ({summary['mode']} run)</h1>
<p>{sizes['offline_paths']} offline paths planned from the identified belt model;
{sizes['demonstrations']} of them corrected by the simulated person as training
demonstrations (truth seeds {seeds['demonstrations']}–{seeds['demonstrations'] +
sizes['demonstrations'] - 1}); every condition run on the same {sizes['held_out']} unseen
task instances (truth seeds {held_out[0]}–{held_out[-1]}). An episode succeeds when the belt
is seated on both pulleys, released, and its tension stayed below the limit throughout.</p>
<h2>Success on unseen instances</h2>
{_table(['condition', 'episodes', 'successes', 'success rate', '95 % interval (Wilson)',
         'peak tension, mean (N)', 'peak tension, largest (N)',
         'successes inside the force band'], success_rows)}
<p class="note">Force band of the planner: {summary['force_band_n'][0]:.0f}–
{summary['force_band_n'][1]:.0f} N; tension limit of a success: {summary['tension_limit_n']:.0f}
N.</p>
<h2>Policies</h2>
{_table(['policy', 'state', 'target pulley', 'human demonstrations', 'virtual demonstrations',
         'validation RMSE of the kept network (mm)', 'trained on'], policy_rows)}
<p class="note">The policies learn from {'every demonstration' if
summary['training_demonstrations'] == 'all' else 'the demonstrations that succeeded'}:
{html.escape(summary['training_note'])}. Their state is the tool's position relative to the
target pulley: as measured in each demonstration and given as the goal of each served path
(the pulley's real place), or the task board's modelled one for all.</p>
<h2>Executed paths against the same instance's human-corrected path</h2>
{_table(['paths', 'instances', 'RMSE (mm)', 'DTW per point (mm)', 'Fréchet (mm)'],
        metric_rows)}
<h2>Size of the corrections</h2>
{_table(['episodes', 'count', 'RMS, mean (mm)', 'largest (mm)'], correction_rows)}
<h2>Pictures</h2>{figures}
<h2>Recording</h2>
<p>{summary['recording']['episodes']} episode bags: {summary['recording']['incomplete']}
incomplete, {summary['recording']['lost_messages']} messages lost;
{summary['recording']['recorded_again']} episodes recorded again because a bag was
incomplete (the {summary['recording']['incomplete_bags_kept']} incomplete bags are kept
beside them); {summary['recording']['spanning_their_episode']} bags whose log times (sim
time) span their episode.</p>
<h2>Identified belt model</h2>
<p>Hunt-Crossley F = k d<sup>β</sup> + λ d<sup>β</sup> ḋ from the pull test:
k = {model['k']:.0f} N/m<sup>β</sup>, β = {model['beta']:.3f}, λ = {model['lam']:.0f}
N s/m<sup>β+1</sup>.</p>
<h2>Time per stage</h2>
{_table(['stage', 'minutes'], stage_rows)}
<h2>Episodes</h2>
{_table(['episode', 'condition', 'truth seed', 'outcome', 'reason of failure',
         'peak tension (N)', 'bag'], episode_rows)}
</body></html>
"""


def write_report(run_dir: Path, record: dict, sizes, seeds: dict, episodes: dict[str, dict],
                 held_out_ids: dict[str, list[str]], demonstration_ids: list[str],
                 policies: dict, board) -> dict:
    """Write summary.json, report.html and its figures into `run_dir`; returns the summary.

    `seeds`: the truth seeds of the run (`demonstrations`: the first; `held_out`: all of
    them); `policies`: per trained policy its state, its demonstrations and fit."""
    stages = record['stages']
    force_band = tuple(stages['offline_paths']['artefacts']['force_band_n'])
    summary, traces = summarise(episodes, held_out_ids, demonstration_ids, force_band,
                                sizes.virtual_demonstrations)
    limits = [e['metrics'].get('tension_limit_n') for e in episodes.values()
              if e.get('metrics', {}).get('tension_limit_n')]
    train = stages['train']['artefacts']
    summary.update({
        'mode': record['mode'], 'sizes': vars(sizes), 'seeds': seeds,
        'tension_limit_n': float(limits[0]) if limits else float('nan'),
        'hunt_crossley': stages['identify']['artefacts']['hunt_crossley'],
        'policies': policies,
        'training_demonstrations': train['selection'],
        'training_note': train['note'],
        'stage_seconds': {stage: entry['seconds'] for stage, entry in stages.items()},
        'episodes': {name: {**{key: e[key] for key in ('condition', 'seed', 'path_index',
                                                      'success', 'outcome', 'peak_tension_n',
                                                      'wall_time_s', 'bag')},
                            'failure_reason': failure_reason(e['outcome'], e['metrics']),
                            **{key: e[key] for key in ('correction_rms_mm',
                                                       'correction_max_mm') if key in e}}
                     for name, e in episodes.items()
                     if name in demonstration_ids
                     or any(name in ids for ids in held_out_ids.values())},
    })
    labels = summary['labels']
    _plot_success_rates(summary['table'], run_dir / 'success_rates.png')
    _plot_paths_3d(traces, held_out_ids, labels, board, run_dir / 'paths_3d.png')
    _plot_paths_top(traces, held_out_ids, labels, board, run_dir / 'paths_top.png')
    _plot_tension(traces, held_out_ids, labels, force_band, summary['tension_limit_n'],
                  run_dir / 'tension.png')
    (run_dir / 'summary.json').write_text(json.dumps(summary, indent=2))
    (run_dir / 'report.html').write_text(_html(summary, run_dir))
    return summary


