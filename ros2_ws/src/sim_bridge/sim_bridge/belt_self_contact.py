"""Compiled self-contact of the belt model (numba), in the board frame.

Two stretches of the belt that come closer than its cross-section push apart, with
friction; `closest_strands` tells a belt caught on itself (a loop over a flange, say).
Split from `belt_kernels`, which calls `separate_strands` in every substep.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# Edges this many apart round the ring or more can touch each other (self-contact). Nearer
# ones are the belt's own bend: two edges apart meet only in a fold tighter than the belt
# is thick, which the node spacing (5 mm, more than the 4 mm cross-section) already resolves.
SELF_CONTACT_SEPARATION = 3


@njit(cache=True, inline='always')
def node_distance(a, i, b, j):
    """|a[i] - b[j]| for (N, 3) arrays, without temporaries."""
    return math.sqrt((a[i, 0] - b[j, 0]) ** 2 + (a[i, 1] - b[j, 1]) ** 2
                     + (a[i, 2] - b[j, 2]) ** 2)


@njit(cache=True, inline='always')
def _closest_on_segments(p0, p1, q0, q1):
    """Parameters (s, t) in [0, 1] of the closest points of segments p0-p1 and q0-q1."""
    d1x, d1y, d1z = p1[0] - p0[0], p1[1] - p0[1], p1[2] - p0[2]
    d2x, d2y, d2z = q1[0] - q0[0], q1[1] - q0[1], q1[2] - q0[2]
    rx, ry, rz = p0[0] - q0[0], p0[1] - q0[1], p0[2] - q0[2]
    a = d1x * d1x + d1y * d1y + d1z * d1z
    e = d2x * d2x + d2y * d2y + d2z * d2z
    f = d2x * rx + d2y * ry + d2z * rz
    c = d1x * rx + d1y * ry + d1z * rz
    b = d1x * d2x + d1y * d2y + d1z * d2z
    denominator = a * e - b * b
    s = 0.0
    if denominator > 1e-18 * a * e:   # not parallel: the lines' closest point, clamped
        s = min(max((b * f - c * e) / denominator, 0.0), 1.0)
    t = (b * s + f) / e if e > 1e-18 else 0.0
    if t < 0.0:
        t = 0.0
        s = min(max(-c / a, 0.0), 1.0) if a > 1e-18 else 0.0
    elif t > 1.0:
        t = 1.0
        s = min(max((b - c) / a, 0.0), 1.0) if a > 1e-18 else 0.0
    return s, t


@njit(cache=True, inline='always')
def _strand_gap(positions, e, g, gap):
    """Closest points of edges e and g: their parameters (s, t) along each edge and their
    distance; gap[3] gets the vector from edge g's point to edge e's."""
    n = positions.shape[0]
    e1, g1 = (e + 1) % n, (g + 1) % n
    s, t = _closest_on_segments(positions[e], positions[e1], positions[g], positions[g1])
    length = 0.0
    for axis in range(3):
        gap[axis] = ((1.0 - s) * positions[e, axis] + s * positions[e1, axis]
                     - (1.0 - t) * positions[g, axis] - t * positions[g1, axis])
        length += gap[axis] ** 2
    return s, t, math.sqrt(length)


@njit(cache=True)
def closest_strands(positions):
    """The smallest distance between the centre lines of two edges that may touch (at least
    SELF_CONTACT_SEPARATION apart round the ring), and the pair's first edges."""
    n = positions.shape[0]
    closest, first, second = 1e9, -1, -1
    gap = np.empty(3)
    for e in range(n):
        for g in range(e + SELF_CONTACT_SEPARATION, n):
            if g - e > n - SELF_CONTACT_SEPARATION:
                break
            distance = _strand_gap(positions, e, g, gap)[2]
            if distance < closest:
                closest, first, second = distance, e, g
    return closest, first, second


@njit(cache=True)
def separate_strands(positions, start, weights, diameter, friction, pushes):
    """Push apart every pair of edges closer than the belt's diameter (self-contact), one
    Gauss-Seidel pass; friction takes back the contact points' relative sliding since
    `start`, up to `friction` times the push. `weights[i]` is node i's inverse mass (0:
    fixed); `pushes[i]` gets the sum of node i's normal pushes."""
    n = positions.shape[0]
    middles = np.empty((n, 3))
    reach = np.empty(n)
    for e in range(n):
        f = (e + 1) % n
        for axis in range(3):
            middles[e, axis] = 0.5 * (positions[e, axis] + positions[f, axis])
        reach[e] = 0.5 * node_distance(positions, f, positions, e)
    normal = np.empty(3)
    sliding = np.empty(3)
    for e in range(n):
        for g in range(e + SELF_CONTACT_SEPARATION, n):   # each pair once
            if g - e > n - SELF_CONTACT_SEPARATION:
                break
            near = reach[e] + reach[g] + diameter
            if ((middles[e, 0] - middles[g, 0]) ** 2 + (middles[e, 1] - middles[g, 1]) ** 2
                    + (middles[e, 2] - middles[g, 2]) ** 2) > near * near:
                continue
            a0, a1, b0, b1 = e, (e + 1) % n, g, (g + 1) % n
            s, t, length = _strand_gap(positions, e, g, normal)
            depth = diameter - length
            if depth <= 0.0:
                continue
            if length < 1e-9:
                continue    # exactly through each other: no direction to push in
            for axis in range(3):
                normal[axis] /= length
            wa0, wa1 = weights[a0] * (1.0 - s), weights[a1] * s
            wb0, wb1 = weights[b0] * (1.0 - t), weights[b1] * t
            total = wa0 * (1.0 - s) + wa1 * s + wb0 * (1.0 - t) + wb1 * t
            if total <= 0.0:
                continue
            # Relative sliding of the contact points during this substep, tangential part.
            along = 0.0
            for axis in range(3):
                sliding[axis] = ((1.0 - s) * (positions[a0, axis] - start[a0, axis])
                                 + s * (positions[a1, axis] - start[a1, axis])
                                 - (1.0 - t) * (positions[b0, axis] - start[b0, axis])
                                 - t * (positions[b1, axis] - start[b1, axis]))
                along += sliding[axis] * normal[axis]
            slide = 0.0
            for axis in range(3):
                sliding[axis] -= along * normal[axis]
                slide += sliding[axis] ** 2
            slide = math.sqrt(slide)
            grip = min(1.0, friction * depth / slide) if slide > 1e-12 else 0.0
            for axis in range(3):
                move = (depth * normal[axis] - grip * sliding[axis]) / total
                positions[a0, axis] += wa0 * move
                positions[a1, axis] += wa1 * move
                positions[b0, axis] -= wb0 * move
                positions[b1, axis] -= wb1 * move
                push = depth * normal[axis] / total
                pushes[a0, axis] += wa0 * push
                pushes[a1, axis] += wa1 * push
                pushes[b0, axis] -= wb0 * push
                pushes[b1, axis] -= wb1 * push
