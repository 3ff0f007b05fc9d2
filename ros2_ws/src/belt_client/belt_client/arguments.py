"""Checks of what a caller hands the client: seeds, poses, sim times (ValueError if bad)."""

from __future__ import annotations

import math
import numbers

import numpy as np

NOMINAL_SEED = -1          # the sim's seed of the nominal world
MAX_SEED = 2 ** 31 - 1     # the sim's `seed` parameter's range: -1 .. MAX_SEED
ROTATION_TOLERANCE = 1e-6  # how far from orthonormal a pose's rotation may be


def check_seed(seed: object) -> int:
    """`seed` as the sim's truth seed: an integer in -1 .. 2**31 - 1 (-1: the nominal world)."""
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral):
        if isinstance(seed, numbers.Real) and not math.isfinite(seed):
            raise ValueError(f'seed must be an integer in {NOMINAL_SEED}..{MAX_SEED}, got '
                             f'{seed!r}')
        raise ValueError(f'seed must be an integer in {NOMINAL_SEED}..{MAX_SEED} '
                         f'({NOMINAL_SEED}: the nominal world), got {seed!r} '
                         f'({type(seed).__name__})')
    if not NOMINAL_SEED <= int(seed) <= MAX_SEED:
        raise ValueError(f'seed must be in {NOMINAL_SEED}..{MAX_SEED} ({NOMINAL_SEED}: the '
                         f'nominal world), got {int(seed)}')
    return int(seed)


def check_pose(transform: object, what: str) -> np.ndarray:
    """`transform` as a 4x4 rigid transform (a copy): finite, a rotation, bottom row 0 0 0 1."""
    try:
        matrix = np.array(transform, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f'{what} must be a 4x4 transform, got {transform!r}') from None
    if matrix.shape != (4, 4):
        raise ValueError(f'{what} must be a 4x4 transform, got shape {matrix.shape}')
    if not np.all(np.isfinite(matrix)):
        raise ValueError(f'{what} has non-finite entries: {matrix.tolist()}')
    if not np.array_equal(matrix[3], [0.0, 0.0, 0.0, 1.0]):
        raise ValueError(f'{what}: bottom row must be 0 0 0 1, got {matrix[3].tolist()}')
    rotation = matrix[:3, :3]
    error = float(np.abs(rotation.T @ rotation - np.eye(3)).max())
    if error > ROTATION_TOLERANCE or np.linalg.det(rotation) < 0.0:
        raise ValueError(f'{what}: the upper 3x3 is not a rotation (R^T R off identity by '
                         f'{error:.2g}, det {np.linalg.det(rotation):.3g})')
    return matrix


def check_sim_time(seconds: object, what: str) -> float:
    """`seconds` as a sim time: a finite number >= 0."""
    if isinstance(seconds, bool) or not isinstance(seconds, numbers.Real) \
            or not math.isfinite(seconds) or seconds < 0.0:
        raise ValueError(f'{what} must be a finite sim time >= 0 s, got {seconds!r}')
    return float(seconds)
