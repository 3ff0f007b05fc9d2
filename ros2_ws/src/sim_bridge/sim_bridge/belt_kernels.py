"""Compiled inner loops of the belt model (numba), all in the board frame.

`belt.py` describes the model; these functions are its arithmetic, written as plain loops
so that numba compiles them (cached on disk after the first run). Solids are vertical
cylinders (rows of `cylinders`: centre x, centre y, radius, bottom z, top z) and the plate's
top face (`plate`: half size x, half size y, top z, bottom z), which holds up what is over
the plate and no lower than its bottom (a belt hanging off its edge is not thrown on top).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sim_bridge.belt_self_contact import node_distance, separate_strands

STICK_SPEED = 1e-3     # m/s: a node slipping slower than this may stick
AXIAL_COSINE = 0.7     # a normal this close to the pulley axis belongs to a face
SWEEP_STEP = 0.001     # m: a node that moved farther in a substep is swept for solids it
#                        would have passed through (a 3 mm flange, at 5 mm in a substep)


@njit(cache=True)
def solid_distances(point, cylinders, plate, distance, normal, reach=1e9):
    """Signed distance of `point` to each solid (negative inside) and the outward normals.

    Fills distance[S] and normal[S, 3] with S = len(cylinders) + 1 (the plate last). A solid
    farther than `reach` may be reported as 1e9 instead (the contact loops need no more).
    """
    for s in range(cylinders.shape[0]):
        dx = point[0] - cylinders[s, 0]
        dy = point[1] - cylinders[s, 1]
        outer = cylinders[s, 2] + reach
        if (dx * dx + dy * dy > outer * outer or point[2] > cylinders[s, 4] + reach
                or point[2] < cylinders[s, 3] - reach):
            distance[s] = 1e9
            continue
        rho = math.sqrt(dx * dx + dy * dy)
        if rho > 1e-12:
            ux, uy = dx / rho, dy / rho
        else:
            ux, uy = 1.0, 0.0
        d_radial = rho - cylinders[s, 2]
        above = point[2] - cylinders[s, 4]
        below = cylinders[s, 3] - point[2]
        d_axial = max(above, below)
        sign = 1.0 if above >= below else -1.0
        if d_radial > 0.0 and d_axial > 0.0:   # round the rim: nearest is the edge circle
            corner = math.sqrt(d_radial * d_radial + d_axial * d_axial)
            distance[s] = corner
            normal[s, 0] = ux * d_radial / corner
            normal[s, 1] = uy * d_radial / corner
            normal[s, 2] = sign * d_axial / corner
        elif d_radial >= d_axial:
            distance[s] = d_radial
            normal[s, 0], normal[s, 1], normal[s, 2] = ux, uy, 0.0
        else:
            distance[s] = d_axial
            normal[s, 0], normal[s, 1], normal[s, 2] = 0.0, 0.0, sign
    last = cylinders.shape[0]
    if abs(point[0]) <= plate[0] and abs(point[1]) <= plate[1] and point[2] >= plate[3]:
        distance[last] = point[2] - plate[2]
    else:
        distance[last] = 1e9
    normal[last, 0], normal[last, 1], normal[last, 2] = 0.0, 0.0, 1.0


@njit(cache=True)
def exit_through_entry(start, point, cylinder, normal):
    """For a node whose centre `point` lies inside `cylinder` (a row of `cylinders`): the
    outward normal of the face it came in through, judged from where it was at the
    substep's start, into normal[3]; returns the distance (negative) of `point` beyond that
    face. The nearest face can be the far one: a node carried 2-3 mm into a 3 mm flange in
    one substep was pushed out of the other side, through the flange."""
    dx, dy = start[0] - cylinder[0], start[1] - cylinder[1]
    start_radial = math.sqrt(dx * dx + dy * dy) - cylinder[2]
    start_above = start[2] - cylinder[4]
    start_below = cylinder[3] - start[2]
    px, py = point[0] - cylinder[0], point[1] - cylinder[1]
    rho = math.sqrt(px * px + py * py)
    if start_radial > max(start_above, start_below):   # came in through the rim
        if rho > 1e-12:
            normal[0], normal[1] = px / rho, py / rho
        else:
            normal[0], normal[1] = 1.0, 0.0
        normal[2] = 0.0
        return rho - cylinder[2]
    normal[0], normal[1] = 0.0, 0.0
    if start_above >= start_below:                      # through the top face
        normal[2] = 1.0
        return point[2] - cylinder[4]
    normal[2] = -1.0
    return cylinder[3] - point[2]


@njit(cache=True)
def _stop_before_passing_through(start, point, cylinders, plate, distance, normal, radius):
    """Move `point` back along its way from `start` to the last place, SWEEP_STEP apart,
    before its centre would have entered a solid (the push out then works from the side it
    came from). Only for a node that moved more than SWEEP_STEP: a belt under 100 N pulled
    one 18 mm in a substep, from under a flange to the far side of the next one."""
    travel = math.sqrt((point[0] - start[0]) ** 2 + (point[1] - start[1]) ** 2
                       + (point[2] - start[2]) ** 2)
    if travel <= SWEEP_STEP:
        return
    samples = int(math.ceil(travel / SWEEP_STEP))
    sample = np.empty(3)
    for k in range(1, samples + 1):
        fraction = k / samples
        for axis in range(3):
            sample[axis] = start[axis] + fraction * (point[axis] - start[axis])
        solid_distances(sample, cylinders, plate, distance, normal, radius)
        for s in range(cylinders.shape[0] + 1):
            if distance[s] < 0.0:
                back = (k - 1) / samples
                for axis in range(3):
                    point[axis] = start[axis] + back * (point[axis] - start[axis])
                return


@njit(cache=True)
def contact_basis(point, radius, cylinders, plate, distance, normal, basis):
    """Orthonormal normals of the (up to two) deepest contacts into basis[2, 3]; returns
    how many there are (0, 1 or 2)."""
    solid_distances(point, cylinders, plate, distance, normal, radius)
    first, second = -1, -1
    for s in range(distance.shape[0]):
        if radius - distance[s] >= 0.0:
            if first < 0 or distance[s] < distance[first]:
                second, first = first, s
            elif second < 0 or distance[s] < distance[second]:
                second = s
    basis[:, :] = 0.0
    if first < 0:
        return 0
    basis[0, :] = normal[first]
    if second < 0:
        return 1
    dot = normal[second, 0] * basis[0, 0] + normal[second, 1] * basis[0, 1] \
        + normal[second, 2] * basis[0, 2]
    norm = 0.0
    for axis in range(3):
        basis[1, axis] = normal[second, axis] - dot * basis[0, axis]
        norm += basis[1, axis] ** 2
    norm = math.sqrt(norm)
    if norm < 1e-6:
        basis[1, :] = 0.0
        return 1
    basis[1, :] /= norm
    return 2


@njit(cache=True)
def solve_cyclic(diagonal, coupling, rhs):
    """Solve the symmetric cyclic tridiagonal system A x = rhs, A[e, e] = diagonal[e],
    A[e, e+1 mod N] = A[e+1 mod N, e] = coupling[e] (Sherman-Morrison on Thomas)."""
    n = diagonal.shape[0]
    alpha = coupling[n - 1]      # A[n-1, 0]
    gamma = -diagonal[0]
    b = diagonal.copy()
    b[0] -= gamma
    b[n - 1] -= alpha * alpha / gamma
    lower = np.empty(n)
    upper = np.empty(n)
    for i in range(n):
        lower[i] = coupling[i - 1] if i > 0 else 0.0
        upper[i] = coupling[i] if i < n - 1 else 0.0
    u = np.zeros(n)
    u[0] = gamma
    u[n - 1] = alpha
    x = _thomas(lower, b, upper, rhs)
    z = _thomas(lower, b, upper, u)
    factor = (x[0] + alpha * x[n - 1] / gamma) / (1.0 + z[0] + alpha * z[n - 1] / gamma)
    return x - factor * z


@njit(cache=True)
def _thomas(lower, diagonal, upper, rhs):
    n = diagonal.shape[0]
    c = np.empty(n)
    d = np.empty(n)
    c[0] = upper[0] / diagonal[0]
    d[0] = rhs[0] / diagonal[0]
    for i in range(1, n):
        m = diagonal[i] - lower[i] * c[i - 1]
        c[i] = upper[i] / m
        d[i] = (rhs[i] - lower[i] * d[i - 1]) / m
    x = np.empty(n)
    x[n - 1] = d[n - 1]
    for i in range(n - 2, -1, -1):
        x[i] = d[i] - c[i] * x[i + 1]
    return x


@njit(cache=True, nogil=True)
def step(positions, velocities, edge_force, stuck, held, hold_start, hold_end, dt,
         substeps, rest_edge, edge_stiffness, inverse_mass, gravity, friction, drag, radius,
         cylinders, plate, self_contact):
    """Advance by dt in `substeps` substeps, the held node moving from hold_start to
    hold_end linearly (held < 0: nothing held); strands touch each other if
    `self_contact`."""
    n = positions.shape[0]
    solids = cylinders.shape[0] + 1
    distance = np.empty(solids)
    normal = np.empty((solids, 3))
    basis = np.zeros((n, 2, 3))
    contacts = np.zeros(n, dtype=np.int64)
    for i in range(n):
        if i != held:
            contacts[i] = contact_basis(positions[i], radius, cylinders, plate, distance,
                                        normal, basis[i])
    hold = np.empty(3)
    for index in range(1, substeps + 1):
        for axis in range(3):
            hold[axis] = hold_start[axis] + (hold_end[axis] - hold_start[axis]) * index / substeps
        substep(positions, velocities, edge_force, stuck, held, hold, dt / substeps,
                rest_edge, edge_stiffness, inverse_mass, gravity, friction, drag, radius,
                cylinders, plate, basis, contacts, distance, normal, self_contact)


@njit(cache=True)
def substep(positions, velocities, edge_force, stuck, held, held_position, dt,
            rest_edge, edge_stiffness, inverse_mass, gravity, friction, drag, radius,
            cylinders, plate, basis, contacts, distance, normal, self_contact):
    """Advance the belt by one substep of dt (backward Euler, one Newton step).

    Predict from inertia, gravity and friction; solve every edge constraint at once with
    the contacts in the same solve (a touching node is stuck, i.e. fixed, or free only
    along the surfaces it touches); push strands that overlap apart (with friction), then
    what still penetrates the board out (a fast node stopped before it would pass into a
    solid, a centre that went in out through its entry face, edge midpoints against flange
    faces too); make contacts inelastic; evaluate the force law. Updates positions,
    velocities, edge_force and stuck in place; `basis` and `contacts` hold each node's
    contact normals (computed at the end for the next substep).
    """
    n = positions.shape[0]
    solids = cylinders.shape[0] + 1
    start = positions.copy()

    # Friction from the previous edge forces: stick, or slow the slip.
    decay = math.exp(-drag * dt)
    node_mass = 1.0 / inverse_mass
    net = np.empty(3)
    pull = np.empty(3)
    slip = np.empty(3)
    for i in range(n):
        stuck[i] = False
        for axis in range(3):
            velocities[i, axis] *= decay
        if contacts[i] == 0:
            continue
        previous = (i - 1) % n
        following = (i + 1) % n
        next_length = node_distance(start, following, start, i)
        previous_length = node_distance(start, previous, start, i)
        for axis in range(3):
            net[axis] = (edge_force[i] * (start[following, axis] - start[i, axis]) / next_length
                         + edge_force[previous] * (start[previous, axis] - start[i, axis])
                         / previous_length + gravity[axis] * node_mass)
            pull[axis] = net[axis]
            slip[axis] = velocities[i, axis]
        pressing = 0.0
        for k in range(contacts[i]):
            into = net[0] * basis[i, k, 0] + net[1] * basis[i, k, 1] + net[2] * basis[i, k, 2]
            if into < 0.0:
                pressing -= into
            along = (slip[0] * basis[i, k, 0] + slip[1] * basis[i, k, 1]
                     + slip[2] * basis[i, k, 2])
            for axis in range(3):
                pull[axis] -= into * basis[i, k, axis]
                slip[axis] -= along * basis[i, k, axis]
        limit = friction * pressing
        slip_speed = math.sqrt(slip[0] ** 2 + slip[1] ** 2 + slip[2] ** 2)
        if math.sqrt(pull[0] ** 2 + pull[1] ** 2 + pull[2] ** 2) <= limit \
                and slip_speed < STICK_SPEED:
            stuck[i] = True
        elif slip_speed > 0.0:
            slowdown = min(limit * dt * inverse_mass, slip_speed)
            for axis in range(3):
                velocities[i, axis] -= slowdown * slip[axis] / slip_speed

    # Predict.
    for i in range(n):
        if i == held:
            for axis in range(3):
                positions[i, axis] = held_position[axis]
        elif stuck[i]:
            for axis in range(3):
                positions[i, axis] = start[i, axis]
        else:
            for axis in range(3):
                positions[i, axis] = start[i, axis] + dt * (velocities[i, axis]
                                                            + dt * gravity[axis])

    # Per-node inverse mass: fixed, free, or free along the touched surfaces only.
    weights = np.zeros((n, 3, 3))
    for i in range(n):
        if i == held or stuck[i]:
            continue
        for a in range(3):
            weights[i, a, a] = inverse_mass
            for k in range(contacts[i]):
                for b in range(3):
                    weights[i, a, b] -= inverse_mass * basis[i, k, a] * basis[i, k, b]

    # One Newton step of all edges: (J W J^T + compliance) lambda = -C, i.e. backward
    # Euler on T_e = k_e C_e.
    compliance = 1.0 / (dt * dt * edge_stiffness)
    directions = np.empty((n, 3))
    residual = np.empty(n)
    for e in range(n):
        f = (e + 1) % n
        length = node_distance(positions, f, positions, e)
        for axis in range(3):
            directions[e, axis] = (positions[f, axis] - positions[e, axis]) / max(length, 1e-12)
        residual[e] = -(length - rest_edge)
    w_end = np.zeros((n, 3))     # W of node e+1 times direction e
    w_start = np.zeros((n, 3))   # W of node e times direction e
    diagonal = np.empty(n)
    coupling = np.empty(n)
    for e in range(n):
        f = (e + 1) % n
        for a in range(3):
            for b in range(3):
                w_end[e, a] += weights[f, a, b] * directions[e, b]
                w_start[e, a] += weights[e, a, b] * directions[e, b]
    for e in range(n):
        g = (e + 1) % n
        diagonal[e] = compliance
        coupling[e] = 0.0
        for a in range(3):
            diagonal[e] += directions[e, a] * (w_end[e, a] + w_start[e, a])
            coupling[e] -= w_end[e, a] * directions[g, a]   # edges e and e+1 share node e+1
    multipliers = solve_cyclic(diagonal, coupling, residual)
    for e in range(n):
        f = (e + 1) % n
        for axis in range(3):
            positions[f, axis] += multipliers[e] * w_end[e, axis]
            positions[e, axis] -= multipliers[e] * w_start[e, axis]

    # Strands off each other, then out of the solids (every penetrated one), then edge
    # midpoints off flange faces: the board's solids are rigid, so they come last.
    node_weights = np.empty(n)
    for i in range(n):
        node_weights[i] = 0.0 if i == held or stuck[i] else inverse_mass
    pushes = np.zeros((n, 3))
    if self_contact:
        separate_strands(positions, start, node_weights, 2.0 * radius, friction, pushes)
    movable = np.ones(n, dtype=np.bool_)
    for i in range(n):
        if i == held or stuck[i]:
            movable[i] = False
            continue
        _stop_before_passing_through(start[i], positions[i], cylinders, plate, distance,
                                     normal, radius)
        solid_distances(positions[i], cylinders, plate, distance, normal, radius)
        for s in range(solids):
            if s < solids - 1 and distance[s] < 0.0:   # the centre went in: back out
                distance[s] = exit_through_entry(start[i], positions[i], cylinders[s],
                                                 normal[s])
            depth = radius - distance[s]
            if depth > 0.0:
                for axis in range(3):
                    positions[i, axis] += depth * normal[s, axis]
    # Points along each edge no more than a rest length apart, against flange faces:
    # however far it stretches, a flange cannot pass between two of them (the midpoint
    # alone let a 3 mm flange slip through an edge stretched past 9 mm).
    probe = np.empty(3)
    for e in range(n):
        f = (e + 1) % n
        probes = max(1, int(node_distance(positions, f, positions, e) / rest_edge))
        for k in range(1, probes + 1):
            fraction = k / (probes + 1)
            for axis in range(3):
                probe[axis] = positions[e, axis] + fraction * (positions[f, axis]
                                                               - positions[e, axis])
            solid_distances(probe, cylinders, plate, distance, normal, radius)
            # Flange faces only: the 12 mm plate cannot pass between nodes, and an edge
            # hanging over its rim would be thrown up on top by the push of its top face.
            for s in range(solids - 1):
                depth = radius - distance[s]
                if depth > 0.0 and abs(normal[s, 2]) > AXIAL_COSINE:
                    for axis in range(3):
                        if movable[e]:
                            positions[e, axis] += depth * normal[s, axis]
                        if movable[f]:
                            positions[f, axis] += depth * normal[s, axis]

    # Velocities; contacts are inelastic (no bounce off what pushed a node out). The contact
    # normals found here are the next substep's.
    for i in range(n):
        for axis in range(3):
            velocities[i, axis] = (positions[i, axis] - start[i, axis]) / dt
        if i == held:
            contacts[i] = 0
            continue
        pushed = math.sqrt(pushes[i, 0] ** 2 + pushes[i, 1] ** 2 + pushes[i, 2] ** 2)
        if pushed > 0.0:   # the other strand stops this node, it does not fling it off
            outward = (velocities[i, 0] * pushes[i, 0] + velocities[i, 1] * pushes[i, 1]
                       + velocities[i, 2] * pushes[i, 2]) / pushed
            if outward > 0.0:
                for axis in range(3):
                    velocities[i, axis] -= outward * pushes[i, axis] / pushed
        count = contact_basis(positions[i], radius, cylinders, plate, distance, normal,
                              basis[i])
        contacts[i] = count
        if movable[i]:
            for k in range(count):
                outward = (velocities[i, 0] * basis[i, k, 0] + velocities[i, 1] * basis[i, k, 1]
                           + velocities[i, 2] * basis[i, k, 2])
                if outward > 0.0:
                    for axis in range(3):
                        velocities[i, axis] -= outward * basis[i, k, axis]

    # The elastic force of each edge on the new geometry.
    for e in range(n):
        stretch = node_distance(positions, (e + 1) % n, positions, e) - rest_edge
        edge_force[e] = edge_stiffness * stretch
