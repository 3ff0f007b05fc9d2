"""The experiment's figures from its episodes (pure: no rclpy, no plotting): the table of
success rates with their 95 % Wilson intervals, peak tensions, path metrics against the
held-out human-corrected paths, correction sizes and the reason of every failure.

Episode bags are read back with `rosbags` (independently of the recorder's own reader): the
tool path (`/hybrid_controller/tool_pose`), the reference it followed
(`/experiment/reference`), the controller's correction (`/hybrid_controller/correction`:
measured tool minus reference) and the belt tension (`/sim/belt_state`, z = tension).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from bc_policy.metrics import compare
from belt_client.graph_names import (
    BELT_STATE_TOPIC,
    CORRECTION_TOPIC,
    REFERENCE_TOPIC,
    TOOL_POSE_TOPIC,
)

# Conditions every held-out instance is run under, in the table's order.
CONDITIONS = ('offline', 'human', 'bc_human', 'bc_virtual', 'bc_virtual_position')
WILSON_Z = 1.959964  # the normal quantile of a two-sided 95 % interval
_typestore = get_typestore(Stores.ROS2_JAZZY)


def condition_labels(virtual_count: int) -> dict[str, str]:
    return {'demonstration': 'training demonstrations (human-corrected offline paths)',
            'offline': '(a) offline path alone',
            'human': '(b) offline path, human-corrected',
            'bc_human': '(c) BC on the human demonstrations',
            'bc_virtual': f'(d) BC on {virtual_count} virtual + the human demonstrations',
            'bc_virtual_position': "(e) as (d), the paper's state only (no phase)"}


def wilson_interval(successes: int, trials: int, z: float = WILSON_Z) -> tuple[float, float]:
    """The Wilson score interval of a success rate (95 % by default); (0, 1) for no trials.

    Unlike the normal approximation it stays inside [0, 1] and is not empty at 0 or n
    successes, which is where a table of 10 episodes often is."""
    if trials == 0:
        return 0.0, 1.0
    rate = successes / trials
    denominator = 1.0 + z * z / trials
    centre = (rate + z * z / (2 * trials)) / denominator
    half = z * math.sqrt(rate * (1.0 - rate) / trials + z * z / (4 * trials * trials)) \
        / denominator
    # At 0 or n successes one bound is exactly 0 or 1 (rounding put it a hair inside).
    return (0.0 if successes == 0 else max(0.0, centre - half),
            1.0 if successes == trials else min(1.0, centre + half))


def _seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


EPISODE_TOPICS = (TOOL_POSE_TOPIC, REFERENCE_TOPIC, BELT_STATE_TOPIC, CORRECTION_TOPIC)


def read_episode_bag(bag: Path, topics: tuple[str, ...] = EPISODE_TOPICS
                     ) -> dict[str, np.ndarray]:
    """Tool path, reference, correction and tension of one episode bag (s of sim time); of
    `topics` only (the others' series empty): each 500 Hz topic costs its deserialization."""
    series: dict[str, list] = {'tool_t': [], 'tool_position': [], 'correction_ns': [],
                               'correction': [], 'tension_t': [], 'tension': []}
    reference = np.zeros((0, 3))
    with AnyReader([Path(bag)], default_typestore=_typestore) as reader:
        connections = [c for c in reader.connections if c.topic in topics]
        for connection, _, raw in reader.messages(connections=connections):
            message = reader.deserialize(raw, connection.msgtype)
            if connection.topic == TOOL_POSE_TOPIC:
                p = message.pose.position
                series['tool_t'].append(_seconds(message.header.stamp))
                series['tool_position'].append((p.x, p.y, p.z))
            elif connection.topic == BELT_STATE_TOPIC:
                series['tension_t'].append(_seconds(message.header.stamp))
                series['tension'].append(message.vector.z)
            elif connection.topic == CORRECTION_TOPIC:
                v = message.vector
                stamp = message.header.stamp
                series['correction_ns'].append(stamp.sec * 1_000_000_000 + stamp.nanosec)
                series['correction'].append((v.x, v.y, v.z))
            else:
                reference = np.array([(pose.pose.position.x, pose.pose.position.y,
                                       pose.pose.position.z) for pose in message.poses])
    traces = {name: np.array(values) for name, values in series.items()}
    traces['correction_ns'] = traces['correction_ns'].astype(np.int64)
    for name in ('tool_position', 'correction'):
        traces[name] = traces[name].reshape(-1, 3)
    traces['reference'] = reference
    return traces


def recorded_from_the_start(traces: dict[str, np.ndarray], start_s: float) -> bool:
    """Whether the bag holds the episode from its reference's start: the controller's first
    correction, stamped at the start, is in it (within 10 ms). The recorder is started
    after the reset, while sim time runs; one that matched its topics late on a loaded
    machine began after the start (a Ray cell in CI: the first 0.39 s of corrections
    missing, and a correction RMS 2 % off)."""
    stamps = traces['correction_ns']
    return len(stamps) > 0 and stamps[0] <= int(round(start_s * 1e9)) + 10_000_000


def correction_while_following(traces: dict[str, np.ndarray], start_s: float,
                               release_s: float) -> np.ndarray:
    """The correction (N, 3) m stamped from the reference's start to the release. The
    samples the recorder got after the release depend on when it was stopped (the
    controller's last ones can still be on their way), so a correction measured over the
    whole bag differed in its fourth digit between cells. Both ends are taken half a
    millisecond early: no 2 ms sim step lies on one, whatever the last bits of the
    episode's sim times."""
    first = int(round(start_s * 1e9)) - 500_000
    last = int(round(release_s * 1e9)) - 500_000
    stamps = traces['correction_ns']
    return traces['correction'][(stamps > first) & (stamps < last)]


def correction_size(correction: np.ndarray) -> dict[str, float]:
    """RMS and largest magnitude (mm) of a correction trace (N, 3) m."""
    if len(correction) == 0:
        return {'correction_rms_mm': float('nan'), 'correction_max_mm': float('nan')}
    magnitude = np.linalg.norm(correction, axis=1) * 1e3
    return {'correction_rms_mm': float(np.sqrt(np.mean(magnitude ** 2))),
            'correction_max_mm': float(magnitude.max())}


def failure_reason(outcome: str, metrics: dict) -> str:
    """Why an episode failed, in words ('' for a success)."""
    if outcome != 'released':
        return outcome  # the path was refused, or the episode could not run
    if metrics.get('success'):
        return ''
    if metrics.get('reason'):
        return str(metrics['reason'])
    reasons = []
    if not metrics.get('released', True):
        reasons.append('not released')
    if not metrics.get('peak_tension_ok', True):
        reasons.append(f'peak tension {metrics["peak_tension_n"]:.1f} N reached the '
                       f'{metrics["tension_limit_n"]:.0f} N limit')
    if not metrics.get('seated_target', True):
        reasons.append('not seated on the target pulley')
    if not metrics.get('loops_other', True):
        reasons.append('off the large pulley')
    if metrics.get('caught_on_itself', False):
        first, second = metrics['closest_strands_edges']
        reasons.append(f'caught on itself (edges {first} and {second} '
                       f'{1e3 * metrics["closest_strands_m"]:.1f} mm apart)')
    if metrics.get('seated_target', True) and metrics.get('loops_other', True) \
            and not metrics.get('seated', True):
        reasons.append(f'out of the groove plane by '
                       f'{1e3 * metrics["max_height_off_groove_plane_m"]:.1f} mm')
    return '; '.join(reasons) or 'not seated'


def table_row(key: str, label: str, episodes: list[dict], force_upper: float) -> dict:
    peaks = np.array([e['peak_tension_n'] for e in episodes], dtype=float)
    successes = [e for e in episodes if e['success']]
    low, high = wilson_interval(len(successes), len(episodes))
    finite = peaks[np.isfinite(peaks)]
    return {'key': key, 'condition': label, 'episodes': len(episodes),
            'successes': len(successes),
            'success_rate': len(successes) / len(episodes) if episodes else float('nan'),
            'success_rate_ci95': [low, high],
            'peak_tension_mean_n': float(finite.mean()) if len(finite) else float('nan'),
            'peak_tension_max_n': float(finite.max()) if len(finite) else float('nan'),
            'successes_within_force_band': sum(e['peak_tension_n'] <= force_upper
                                               for e in successes),
            'seeds': sorted({e['seed'] for e in episodes})}


def load_episodes(run_dir: Path) -> dict[str, dict]:
    return {path.stem: json.loads(path.read_text())
            for path in sorted((run_dir / 'episodes').glob('*.json'))}


def summarise(episodes: dict[str, dict], held_out_ids: dict[str, list[str]],
              demonstration_ids: list[str], force_band: tuple[float, float],
              virtual_count: int) -> tuple[dict, dict]:
    """(summary, traces by episode id) of a run's episodes: the table (training
    demonstrations, then each condition on the held-out instances `held_out_ids[condition]`,
    in instance order), path metrics against the same instance's human-corrected path, and
    the correction sizes of the human-corrected episodes."""
    labels = condition_labels(virtual_count)
    wanted = demonstration_ids + [i for ids in held_out_ids.values() for i in ids]
    traces = {name: read_episode_bag(Path(episodes[name]['bag'])) for name in wanted
              if name in episodes}
    demonstrations = [episodes[i] for i in demonstration_ids if i in episodes]
    table = [table_row('demonstration', labels['demonstration'], demonstrations,
                       force_band[1])]
    table += [table_row(c, labels[c], [episodes[i] for i in ids if i in episodes],
                        force_band[1]) for c, ids in held_out_ids.items()]
    path_metrics = {}
    human_ids = held_out_ids.get('human', [])
    for condition, ids in held_out_ids.items():
        if condition == 'human':
            continue
        rows = [compare(traces[other]['tool_position'], traces[human]['tool_position'])
                for other, human in zip(ids, human_ids)
                if other in traces and human in traces
                and len(traces[other]['tool_position']) > 1
                and len(traces[human]['tool_position']) > 1]
        if rows:
            path_metrics[condition] = {key: float(np.mean([row[key] for row in rows]))
                                       for key in ('rmse_mm', 'dtw_mm_per_point',
                                                   'frechet_mm')} | {'instances': len(rows)}
    corrections = {}
    for key, ids in (('demonstration', demonstration_ids), ('human', human_ids)):
        sizes = [episodes[i] for i in ids if i in episodes and 'correction_rms_mm' in episodes[i]]
        if sizes:
            corrections[key] = {
                'episodes': len(sizes),
                'rms_mm_mean': float(np.nanmean([e['correction_rms_mm'] for e in sizes])),
                'largest_mm': float(np.nanmax([e['correction_max_mm'] for e in sizes]))}
    summary = {'labels': labels, 'force_band_n': list(force_band), 'table': table,
               'path_metrics_against_held_out_human': path_metrics,
               'corrections': corrections,
               'recording': recording([episodes[i] for i in wanted if i in episodes])}
    return summary, traces


def recording(episodes: list[dict]) -> dict:
    """Whether every episode's bag holds every message, at the time it happened: bags
    recorded again (their incomplete attempts are kept), bags still incomplete, and bags
    whose log times span the episode (at least its reference's duration)."""
    def span_s(report: dict) -> float:
        log_time = report.get('log_time', {})
        if log_time.get('start_ns') is None or log_time.get('end_ns') is None:
            return 0.0
        return (log_time['end_ns'] - log_time['start_ns']) * 1e-9
    return {
        'episodes': len(episodes),
        'recorded_again': sum(bool(e.get('incomplete')) for e in episodes),
        'incomplete_bags_kept': sum(len(e.get('incomplete', [])) for e in episodes),
        'incomplete': sum(not e['recorder'].get('complete', False) for e in episodes),
        'spanning_their_episode': sum(span_s(e['recorder']) >= e['reference_duration_s']
                                      for e in episodes),
        'lost_messages': sum(e['recorder'].get('lost', 0) for e in episodes)}
