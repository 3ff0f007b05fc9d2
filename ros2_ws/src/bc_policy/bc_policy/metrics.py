"""Distances between two paths given as point sequences (n, d) and (m, d): pure numpy.

- `dtw`: dynamic time warping, the smallest sum of point distances over monotone
  alignments that match both ends (each point matched at least once).
- `discrete_frechet`: the discrete Frechet distance (Eiter & Mannila 1994), the smallest
  over those alignments of the largest matched distance.
- `rmse`: both paths resampled to the same number of points equally spaced in arc length,
  then the root mean square of the distances between corresponding points.

DTW and Frechet fill their dynamic programmes one anti-diagonal at a time (cells with the
same i + j depend only on the two diagonals before), so the loop is over n + m diagonals
rather than n * m cells.
"""

from __future__ import annotations

import numpy as np

from bc_policy.tool_path import resample_by_arc_length

DEFAULT_RESAMPLE_COUNT = 200


def _points(path: np.ndarray, name: str) -> np.ndarray:
    path = np.asarray(path, dtype=float)
    if path.ndim != 2 or len(path) < 1:
        raise ValueError(f'{name} must be an (n, d) array of points with n >= 1, '
                         f'got shape {path.shape}')
    if not np.all(np.isfinite(path)):
        raise ValueError(f'{name} holds NaN or infinite values')
    return path


def _distances(first: np.ndarray, second: np.ndarray) -> np.ndarray:
    first, second = _points(first, 'first path'), _points(second, 'second path')
    if first.shape[1] != second.shape[1]:
        raise ValueError(f'paths have points of different dimensions: {first.shape[1]} '
                         f'and {second.shape[1]}')
    return np.linalg.norm(first[:, None, :] - second[None, :, :], axis=2)


def _dynamic_programme(distances: np.ndarray, combine) -> float:
    """cost[i, j] = combine(distances[i, j], min(cost[i-1, j], cost[i, j-1], cost[i-1, j-1]))
    with cost[0, 0] = distances[0, 0]; returns cost[n-1, m-1]."""
    n, m = distances.shape
    cost = np.full((n, m), np.inf)
    cost[0, 0] = distances[0, 0]
    for diagonal in range(1, n + m - 1):
        i = np.arange(max(0, diagonal - m + 1), min(n, diagonal + 1))
        j = diagonal - i
        best = np.full(len(i), np.inf)
        up, left = i > 0, j > 0
        both = up & left
        best[up] = np.minimum(best[up], cost[i[up] - 1, j[up]])
        best[left] = np.minimum(best[left], cost[i[left], j[left] - 1])
        best[both] = np.minimum(best[both], cost[i[both] - 1, j[both] - 1])
        cost[i, j] = combine(distances[i, j], best)
    return float(cost[n - 1, m - 1])


def dtw(first: np.ndarray, second: np.ndarray) -> float:
    """Dynamic time warping distance (sum of matched point distances, path units)."""
    return _dynamic_programme(_distances(first, second), np.add)


def discrete_frechet(first: np.ndarray, second: np.ndarray) -> float:
    """Discrete Frechet distance (path units)."""
    return _dynamic_programme(_distances(first, second), np.maximum)


def rmse(first: np.ndarray, second: np.ndarray, count: int = DEFAULT_RESAMPLE_COUNT) -> float:
    """RMS distance between the paths after resampling each to `count` points equally
    spaced in arc length (path units)."""
    first = resample_by_arc_length(_points(first, 'first path'), count)
    second = resample_by_arc_length(_points(second, 'second path'), count)
    if first.shape[1] != second.shape[1]:
        raise ValueError(f'paths have points of different dimensions: {first.shape[1]} '
                         f'and {second.shape[1]}')
    return float(np.sqrt(np.mean(np.sum((first - second) ** 2, axis=1))))


def compare(first: np.ndarray, second: np.ndarray,
            count: int = DEFAULT_RESAMPLE_COUNT) -> dict[str, float]:
    """All three metrics in millimetres for paths in metres, on arc-length resampled paths
    (DTW per point: its sum divided by `count`, so it does not grow with the resampling)."""
    a = resample_by_arc_length(_points(first, 'first path'), count)
    b = resample_by_arc_length(_points(second, 'second path'), count)
    return {'rmse_mm': 1000.0 * rmse(a, b, count),
            'dtw_mm_per_point': 1000.0 * dtw(a, b) / count,
            'frechet_mm': 1000.0 * discrete_frechet(a, b)}


def distance_to_polyline(points: np.ndarray, polyline: np.ndarray) -> np.ndarray:
    """Shortest distance from each point to a polyline (both (N, 3)): how far a followed
    path strays from the one it followed, whatever the timing."""
    starts, ends = polyline[:-1], polyline[1:]
    segments = ends - starts
    lengths = np.maximum(np.einsum('ij,ij->i', segments, segments), 1e-18)
    offsets = points[:, None, :] - starts[None, :, :]
    fractions = np.clip(np.einsum('nij,ij->ni', offsets, segments) / lengths, 0.0, 1.0)
    nearest = starts[None] + fractions[..., None] * segments[None]
    return np.min(np.linalg.norm(points[:, None, :] - nearest, axis=2), axis=1)
