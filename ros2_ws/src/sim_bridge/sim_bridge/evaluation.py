"""Is the belt seated? Geometry of the belt's nodes against the pulleys' grooves (pure)."""

from __future__ import annotations

import math

import numpy as np

from belt_description.task_board import Pulley, TaskBoard

RADIAL_TOLERANCE = 0.0015  # m: node centre within this of the pitch circle counts as seated
AXIAL_TOLERANCE = 0.0015   # m: ... and within this of the groove's mid-plane
WRAP_MARGIN = 0.4          # rad: seated coverage may fall short of the open-belt wrap by this
CAUGHT_TOLERANCE = 0.0005  # m: strands nearer than a diameter and this touch each other


def wrap_angles(board: TaskBoard) -> dict[str, float]:
    """Angle each pulley's pitch circle is wrapped by the seated open belt (rad)."""
    start, target = board.start_pulley, board.target_pulley
    tilt = math.asin(abs(start.pitch_radius - target.pitch_radius) / board.center_distance())
    bigger = start.name if start.pitch_radius >= target.pitch_radius else target.name
    return {name: math.pi + (2.0 if name == bigger else -2.0) * tilt
            for name in (start.name, target.name)}


def groove_coverage(board_p_nodes: np.ndarray, pulley: Pulley) -> tuple[float, int]:
    """Angle round the pulley's axis covered by nodes lying in its groove, and their count.

    Coverage is the full turn less the widest angular gap between seated nodes.
    """
    offset = board_p_nodes[:, :2] - pulley.board_p_center[:2]
    rho = np.linalg.norm(offset, axis=1)
    seated = ((np.abs(rho - pulley.pitch_radius) <= RADIAL_TOLERANCE)
              & (np.abs(board_p_nodes[:, 2] - pulley.groove_height) <= AXIAL_TOLERANCE))
    count = int(np.count_nonzero(seated))
    if count < 2:
        return 0.0, count
    angles = np.sort(np.arctan2(offset[seated, 1], offset[seated, 0]))
    gaps = np.diff(np.append(angles, angles[0] + 2.0 * math.pi))
    return float(2.0 * math.pi - np.max(gaps)), count


def seating(board_p_nodes: np.ndarray, board: TaskBoard) -> dict:
    """Seating metrics of a belt (nodes in the board frame) on the true task board."""
    wraps = wrap_angles(board)
    metrics: dict = {}
    seated = {}
    for name in (board.looped_on, board.target):
        coverage, count = groove_coverage(board_p_nodes, board.pulleys[name])
        metrics[f'{name}_coverage_rad'] = coverage
        metrics[f'{name}_wrap_rad'] = wraps[name]
        metrics[f'{name}_nodes_in_groove'] = count
        seated[name] = coverage >= wraps[name] - WRAP_MARGIN
    groove_plane = board.target_pulley.groove_height
    metrics['max_height_off_groove_plane_m'] = float(
        np.max(np.abs(board_p_nodes[:, 2] - groove_plane)))
    metrics['seated_target'] = bool(seated[board.target])
    metrics['loops_other'] = bool(seated[board.looped_on])
    metrics['seated'] = bool(seated[board.target] and seated[board.looped_on]
                             and metrics['max_height_off_groove_plane_m'] <= 2.0 * AXIAL_TOLERANCE)
    return metrics


def strand_contact(closest: tuple[float, int, int], diameter: float) -> dict:
    """Is the belt caught on itself (two strands crossed or doubled, touching)? From the
    closest two edges that could touch (`ElasticBelt.closest_strands`: distance, edges). A belt
    seated on both pulleys has none nearer than about 10 mm."""
    distance, first, second = closest
    return {'closest_strands_m': distance, 'closest_strands_edges': [first, second],
            'caught_on_itself': bool(distance < diameter + CAUGHT_TOLERANCE)}
