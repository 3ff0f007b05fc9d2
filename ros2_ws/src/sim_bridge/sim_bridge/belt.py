"""The elastic belt: a closed chain of nodes with implicit axial elasticity, contacts, friction.

Pure Python/numpy with numba-compiled inner loops (`belt_kernels`, `belt_self_contact`); no
rclpy, no PyBullet.

Model. The belt's centre line is a ring of `nodes` point masses; edge e joins node e to node
e+1 (mod N) and carries T_e = k_e C_e + lambda d d_dot for stretch C_e = |x_e+1 - x_e| -
l_rest, where d is the loop's elongation (centre-line length minus rest length). A slack
belt has edges at their rest length and bends (no bending stiffness), so it carries no
tension; the edges themselves resist compression as the material does. With every edge at
the same strain this is the planner's loop law F = k d + lambda d d_dot (Hunt-Crossley,
beta = 1) with k = EA / L_rest and k_e = N k.

Why not PyBullet bodies and constraints: the axial mode of an 80-node, 6 g, EA = 600 N belt
sits near 10^4 rad/s, so explicit spring forces need steps under 0.1 ms, and Bullet's
Gauss-Seidel solver left a 50-link chain of hard point-to-point constraints with 14 mm of
gap even at 300 g (and flying apart at 6 g). Here every
substep is backward Euler solved as compliant distance constraints (XPBD form) with a
direct solve of the cyclic tridiagonal system for all edges at once, so the stiffness is
the physical one at any step. Contacts take part in that solve (a touching node slides only
along its surfaces, or sticks by Coulomb's law) and are then enforced by projection out of
the task board's solids, the same primitives PyBullet builds from the task board.

Self-contact. The belt is a tube of its cross-section's diameter round the centre line:
after the edge solve of every substep, any two edges at least three apart round the ring
whose centre lines come nearer than one diameter are pushed apart (mass-weighted, along
their closest points' line, friction taking back their relative sliding up to the belt's
Coulomb coefficient times the push, inelastic), before the board's solids push out what
still penetrates them. Without it crossing strands passed through each other, and a belt
doubled in a groove made the solve blow up. `ElasticBelt.fault` checks every step for the
signs of a solve gone wrong; `ElasticBelt.closest_strands` tells a belt caught on itself.

Mass scaling: the solver accelerates `inertial_mass` (default 0.15 kg) while gravity pulls
with the belt's own weight; a heavier inertia keeps the per-substep motion near kinks small
(what matters is substep^2 / mass). Its costs: an inertial force of inertial_mass x
acceleration, about 0.08 N at the gripper's 0.5 m/s^2, well under the wrist sensor's noise,
and a slack belt that swings as if gravity were 25 times weaker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from belt_description.task_board import TaskBoard
from sim_bridge import belt_kernels, belt_self_contact

GRAVITY = np.array([0.0, 0.0, -9.81])  # m/s^2, base frame (z up)
# Bounds a belt of the task stays well inside, which a solve that blew up passes at once
# (10^12 N was seen before self-contact). Where the belt snaps off a flange's rim or is let
# go under tension, an edge stretches by several millimetres for a substep (10 mm the most
# seen, in a belt pulled to 160 N) and the freed part springs back at 10-40 m/s, as a real
# belt does (its strain times its elastic wave speed, sqrt(EA / mass per length) ~ 200 m/s).
# docs/SIM_BRIDGE.md has the largest values of the robustness runs.
MAX_EDGE_STRETCH = 0.020  # m: an edge at five times its 5 mm rest length
MAX_NODE_SPEED = 100.0    # m/s
# The fastest loop elongation rate the damping term takes: the pull test identifies it at
# gripper rates up to 64 mm/s, which stretch the loop at up to twice that.
MAX_DAMPED_RATE = 0.15    # m/s
# Tension beyond k d is the damping term lambda d d_dot: a third of k d when the loop
# stretches at 0.1 m/s (identified lambda), 3 times k d only at 0.6 m/s, which no gripper
# motion of the task reaches: a jittering solve's rate does.
MAX_TENSION_RATIO = 3.0   # times k d, plus
MAX_TENSION_EXCESS = 5.0  # N


@dataclass(frozen=True)
class BeltParameters:
    rest_length: float        # m, unstretched centre line
    axial_stiffness: float    # EA, N (loop stiffness k = EA / rest_length, N/m)
    damping: float            # Hunt-Crossley lambda of the loop, N s/m^2
    friction: float           # Coulomb coefficient belt/board
    diameter: float = 0.004   # m, cross-section
    mass: float = 0.006       # kg: polyurethane (1.2 g/cm^3), 4 mm x 400 mm; its weight
    inertial_mass: float = 0.15  # kg the solver accelerates (see below)
    drag: float = 5.0         # 1/s, mass-proportional damping of node velocities (air)
    substeps: int = 6         # per physics step: keeps each Newton step small near kinks
    nodes: int = 80           # 5 mm apart: gaps between the 4 mm node spheres stay
    #                           narrower than the 3 mm flanges, so a flange cannot slip through
    rate_filter_time: float = 0.01  # s, low-pass of the elongation rate the damping uses
    #                           (see ElasticBelt.step: the length jitter is not the loop's rate)
    self_contact: bool = True  # strands touch each other (off only to measure what it costs)

    def __post_init__(self) -> None:
        for name in ('rest_length', 'axial_stiffness', 'diameter', 'mass', 'inertial_mass'):
            if not getattr(self, name) > 0.0:
                raise ValueError(f'belt {name} must be positive, got {getattr(self, name)}')
        if self.damping < 0.0 or self.friction < 0.0:
            raise ValueError('belt damping and friction must not be negative')
        if self.nodes < 16:
            raise ValueError(f'belt needs at least 16 nodes, got {self.nodes}')
        if self.substeps < 1:
            raise ValueError(f'belt needs at least one substep, got {self.substeps}')
        if not 0.0 <= self.rate_filter_time <= 1.0:
            raise ValueError(f'belt rate_filter_time must be within [0, 1] s, '
                             f'got {self.rate_filter_time}')

    @property
    def loop_stiffness(self) -> float:
        """k of F = k d: N per metre of loop elongation."""
        return self.axial_stiffness / self.rest_length


class BoardSolids:
    """The task board's solids in the board frame: vertical cylinders and the plate's top.

    Built from `TaskBoard.collision_primitives()`, the same list the PyBullet world and the
    planner's collision model use, so the belt touches exactly what the robot sees.
    """

    def __init__(self, board: TaskBoard) -> None:
        self.base_T_board = board.base_T_board
        board_T_base = np.linalg.inv(board.base_T_board)
        centers, radii, lows, highs = [], [], [], []
        for primitive in board.collision_primitives():
            board_T_primitive = board_T_base @ primitive.base_T_primitive
            if primitive.shape == 'box':
                self.plate_half_xy = 0.5 * np.array(primitive.size[:2])
                self.plate_top = board_T_primitive[2, 3] + 0.5 * primitive.size[2]
                self.plate_bottom = self.plate_top - primitive.size[2]
                continue
            if not np.allclose(board_T_primitive[:3, 2], [0.0, 0.0, 1.0], atol=1e-9):
                raise ValueError(f'{primitive.name}: pulley parts must be along board z')
            radius, length = primitive.size
            centers.append(board_T_primitive[:2, 3])
            radii.append(radius)
            lows.append(board_T_primitive[2, 3] - 0.5 * length)
            highs.append(board_T_primitive[2, 3] + 0.5 * length)
        self.centers = np.array(centers)   # (P, 2)
        self.radii = np.array(radii)       # (P,)
        self.lows = np.array(lows)
        self.highs = np.array(highs)

    def kernel_arrays(self) -> tuple[np.ndarray, np.ndarray]:
        """The solids as `belt_kernels` takes them: cylinder rows (centre x, y, radius,
        bottom z, top z) and the plate (half size x, y, top z, bottom z)."""
        return (np.column_stack([self.centers, self.radii, self.lows, self.highs]),
                np.array([*self.plate_half_xy, self.plate_top, self.plate_bottom]))

    def to_board(self, base_p: np.ndarray) -> np.ndarray:
        rotation, origin = self.base_T_board[:3, :3], self.base_T_board[:3, 3]
        return (base_p - origin) @ rotation

    def to_base_direction(self, board_v: np.ndarray) -> np.ndarray:
        return board_v @ self.base_T_board[:3, :3].T

    def signed_distance(self, board_p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Distance of each point to the nearest solid (negative inside) and its outward normal."""
        distance, normal = self.distances(board_p)
        nearest = np.argmin(distance, axis=1)
        rows = np.arange(len(board_p))
        return distance[rows, nearest], normal[rows, nearest]

    def distances(self, board_p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance (N, S) of each point to each solid and the outward normals (N, S, 3);
        the plate's top is the last solid (infinitely far where a point is not over it)."""
        offset = board_p[:, None, :2] - self.centers[None]          # (N, P, 2)
        rho = np.linalg.norm(offset, axis=2)
        radial = offset / np.maximum(rho, 1e-12)[..., None]
        z = board_p[:, None, 2]
        d_radial = rho - self.radii[None]
        above = z - self.highs[None]
        below = self.lows[None] - z
        d_axial = np.maximum(above, below)
        axial_sign = np.where(above >= below, 1.0, -1.0)
        outside_both = (d_radial > 0.0) & (d_axial > 0.0)
        corner = np.sqrt(np.maximum(d_radial, 0.0) ** 2 + np.maximum(d_axial, 0.0) ** 2)
        distance = np.where(outside_both, corner, np.maximum(d_radial, d_axial))
        use_radial = np.where(outside_both, False, d_radial >= d_axial)
        normal = np.zeros(offset.shape[:2] + (3,))
        normal[..., :2] = np.where(use_radial[..., None], radial, 0.0)
        normal[..., 2] = np.where(use_radial, 0.0, axial_sign)
        if np.any(outside_both):
            corner_normal = np.concatenate(
                [radial * np.maximum(d_radial, 0.0)[..., None],
                 (axial_sign * np.maximum(d_axial, 0.0))[..., None]], axis=2)
            corner_normal /= np.maximum(corner, 1e-12)[..., None]
            normal = np.where(outside_both[..., None], corner_normal, normal)
        # The plate: its top face, wherever a point is over it and not below the plate.
        over_plate = (np.all(np.abs(board_p[:, :2]) <= self.plate_half_xy, axis=1)
                      & (board_p[:, 2] >= self.plate_bottom))
        plate_distance = np.where(over_plate, board_p[:, 2] - self.plate_top, np.inf)
        plate_normal = np.broadcast_to([0.0, 0.0, 1.0], (len(board_p), 1, 3))
        return (np.concatenate([distance, plate_distance[:, None]], axis=1),
                np.concatenate([normal, plate_normal], axis=1))


def resample_closed(polyline: np.ndarray, count: int) -> np.ndarray:
    """`count` points equally spaced by arc length along a closed polyline, from its first point."""
    closed = np.vstack([polyline, polyline[:1]])
    steps = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    arc = np.concatenate([[0.0], np.cumsum(steps)])
    targets = np.arange(count) * arc[-1] / count
    return np.column_stack([np.interp(targets, arc, closed[:, axis]) for axis in range(3)])


def _arc(center: np.ndarray, radius: float, start: float, end: float, z: float,
         samples: int) -> np.ndarray:
    angles = np.linspace(start, end, samples)
    return np.column_stack([center[0] + radius * np.cos(angles),
                            center[1] + radius * np.sin(angles), np.full(samples, z)])


def start_path(board: TaskBoard, rest_length: float, stretch: float = 0.005,
               board_p_grasp: np.ndarray | None = None) -> np.ndarray:
    """Closed centre line of the task's start, board frame, beginning at the grasp point.

    The belt lies in the looped-on pulley's groove on its pitch circle, leaves it along the
    tangent in the groove plane until it clears the upper flange's rim, and runs straight up
    to the gripper on both sides. Where it leaves the circle is chosen so that the centre
    line is `stretch` longer than `rest_length` (with the grasp point well above a low
    flange, a belt wrapped further round than that would slide up over the rim anyway), or,
    for a grasp point too far out for that, where the belt runs taut (stretched more).
    """
    pulley = board.start_pulley
    grasp = board.board_p_grasp if board_p_grasp is None else np.asarray(board_p_grasp, float)
    center, radius = pulley.board_p_center[:2], pulley.pitch_radius
    z = pulley.groove_height
    exit_radius = 0.5 * pulley.flange_diameter + 0.5 * board.belt.cross_section_diameter + 3e-4
    along_exit = math.sqrt(exit_radius ** 2 - radius ** 2)
    exit_angle = math.atan2(along_exit, radius)   # between tangent point and rim exit
    toward = grasp[:2] - center
    heading = math.atan2(toward[1], toward[0])
    if abs(grasp[2] - z) < 0.5 * pulley.groove_width:
        # Held in the groove plane: the belt leaves the pitch circle along the tangents
        # through the grasp point, and its length is what that geometry makes it.
        leave = math.acos(radius / np.linalg.norm(toward))
        arc = _arc(center, radius, heading + leave, heading - leave + 2.0 * math.pi, z, 720)
        return np.vstack([grasp[None], arc])

    def path(offset: float) -> np.ndarray:
        # Tangent points at heading +- (offset + exit_angle); exits at heading +- offset.
        leave = offset + exit_angle
        arc = _arc(center, radius, heading + leave, heading - leave + 2.0 * math.pi, z, 720)
        exits = [center + exit_radius * np.array([math.cos(heading + sign * offset),
                                                   math.sin(heading + sign * offset)])
                 for sign in (1.0, -1.0)]
        return np.vstack([grasp[None], [[*exits[0], z]], arc, [[*exits[1], z]]])

    def length(points: np.ndarray) -> float:
        return float(np.sum(np.linalg.norm(np.diff(np.vstack([points, points[:1]]), axis=0),
                                           axis=1)))

    target = rest_length * (1.0 + stretch)
    # The length falls as the exits move apart, until the strands run straight from the
    # tangent points' rim exits to the gripper (the taut shape), then grows again as they
    # would cut round the pulley. A grasp point farther out than that stretches the belt
    # beyond `stretch`: the taut shape is the start then.
    offsets = np.linspace(0.0, math.pi - exit_angle - 1e-3, 400)
    taut = float(offsets[int(np.argmin([length(path(offset)) for offset in offsets]))])
    if target <= length(path(taut)):
        return path(taut)
    if length(path(0.0)) < target:
        raise ValueError(f'no start shape of length {target:.4f} m for this grasp point')
    low, high = 0.0, taut
    for _ in range(60):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if length(path(middle)) > target else (low, middle)
    return path(0.5 * (low + high))


def seated_path(board: TaskBoard) -> np.ndarray:
    """Closed centre line seated on both pitch circles (open belt), board frame."""
    big, small = sorted(board.pulleys.values(), key=lambda pulley: -pulley.pitch_radius)
    c1, c2 = big.board_p_center[:2], small.board_p_center[:2]
    r1, r2 = big.pitch_radius, small.pitch_radius
    along = c2 - c1
    distance = np.linalg.norm(along)
    heading = math.atan2(along[1], along[0])
    # The outward normal of each straight span makes this angle with the centre line.
    alpha = math.acos((r1 - r2) / distance)
    z = big.groove_height
    # Clockwise round each far side: the small arc passes `heading`, the big one the opposite.
    small_arc = _arc(c2, r2, heading + alpha, heading - alpha, z, 360)
    big_arc = _arc(c1, r1, heading - alpha, heading + alpha - 2.0 * math.pi, z, 720)
    return np.vstack([small_arc, big_arc])




class ElasticBelt:
    """State and stepping of the belt. The state is kept in the board frame; the interface
    speaks the robot base frame."""

    def __init__(self, parameters: BeltParameters, solids: BoardSolids,
                 base_p_nodes: np.ndarray) -> None:
        if base_p_nodes.shape != (parameters.nodes, 3):
            raise ValueError(f'need {parameters.nodes} node positions, got {base_p_nodes.shape}')
        self.parameters = parameters
        self.solids = solids
        count = parameters.nodes
        self.rest_edge = parameters.rest_length / count
        self.edge_stiffness = count * parameters.loop_stiffness
        self.radius = 0.5 * parameters.diameter
        self._rotation = solids.base_T_board[:3, :3]
        self._origin = solids.base_T_board[:3, 3]
        self._positions = solids.to_board(np.asarray(base_p_nodes, dtype=float)).copy()
        self._velocities = np.zeros_like(self._positions)
        self.edge_force = np.zeros(count)  # N, per edge after the last step (< 0: pushed)
        self.stuck = np.zeros(count, dtype=bool)
        self.elongation_rate = 0.0         # m/s, low-passed (rate_filter_time)
        self.held: int | None = None
        self._held_position = np.zeros(3)  # board frame
        self.gripper_force = np.zeros(3)   # N, the belt's pull on the gripper (base frame)
        self._inverse_mass = count / parameters.inertial_mass
        # The belt's weight stays its own; only its inertia is scaled.
        self._gravity = (GRAVITY @ self._rotation) * parameters.mass / parameters.inertial_mass
        self._cylinders, self._plate = solids.kernel_arrays()

    # --- queries -------------------------------------------------------------------------
    @property
    def positions(self) -> np.ndarray:
        """Node positions (N, 3), base frame."""
        return self._positions @ self._rotation.T + self._origin

    @property
    def velocities(self) -> np.ndarray:
        return self._velocities @ self._rotation.T

    def board_positions(self) -> np.ndarray:
        return self._positions.copy()

    def edge_lengths(self) -> np.ndarray:
        return np.linalg.norm(np.roll(self._positions, -1, axis=0) - self._positions, axis=1)

    def length(self) -> float:
        """Centre-line length (m)."""
        return float(np.sum(self.edge_lengths()))

    def elongation(self) -> float:
        """Centre-line length minus the rest length (m); negative when slack."""
        return self.length() - self.parameters.rest_length

    def tension(self) -> float:
        """Mean edge tension (N) after the last step; zero for a slack belt."""
        return max(float(np.mean(self.edge_force)), 0.0)

    def max_edge_stretch(self) -> float:
        """Largest stretch of any edge beyond its rest length (m): the belt's widest gap."""
        return float(np.max(self.edge_lengths()) - self.rest_edge)

    def max_speed(self) -> float:
        return float(np.max(np.linalg.norm(self._velocities, axis=1)))

    def closest_strands(self) -> tuple[float, int, int]:
        """Smallest distance (m) between the centre lines of two edges that could touch
        (three or more apart round the ring), and those two edges."""
        distance, first, second = belt_self_contact.closest_strands(self._positions)
        return float(distance), int(first), int(second)

    def fault(self) -> str | None:
        """What is wrong with the state after the last step, if it is not a belt's state
        (a solve that blew up): None when all is well."""
        if not (np.all(np.isfinite(self._positions)) and np.all(np.isfinite(self._velocities))
                and np.all(np.isfinite(self.edge_force))):
            return 'non-finite state'
        stretch = self.max_edge_stretch()
        if stretch > MAX_EDGE_STRETCH:
            return f'edge stretched {1e3 * stretch:.2f} mm (bound {1e3 * MAX_EDGE_STRETCH:g} mm)'
        speed = self.max_speed()
        if speed > MAX_NODE_SPEED:
            return f'node at {speed:.1f} m/s (bound {MAX_NODE_SPEED:g} m/s)'
        elastic = self.parameters.loop_stiffness * max(self.elongation(), 0.0)
        if self.tension() > MAX_TENSION_RATIO * elastic + MAX_TENSION_EXCESS:
            return (f'tension {self.tension():.1f} N where the elongation gives '
                    f'{elastic:.1f} N')
        return None

    # --- grasp ---------------------------------------------------------------------------
    def grasp(self, base_p_gripper: np.ndarray, reach: float) -> bool:
        """Hold the node nearest the gripper point if it is within `reach` (m)."""
        board_p = self.solids.to_board(np.asarray(base_p_gripper, dtype=float)[None])[0]
        distances = np.linalg.norm(self._positions - board_p, axis=1)
        nearest = int(np.argmin(distances))
        if distances[nearest] > reach:
            return False
        self.held, self._held_position = nearest, board_p
        self._positions[nearest] = board_p
        self._velocities[nearest] = 0.0
        return True

    def release(self) -> None:
        self.held = None
        self.gripper_force = np.zeros(3)

    # --- stepping ------------------------------------------------------------------------
    def step(self, dt: float, base_p_gripper: np.ndarray | None = None) -> None:
        """Advance by dt in `substeps` substeps; the held node follows the gripper point,
        interpolated linearly across the substeps."""
        parameters = self.parameters
        start_hold = self._held_position.copy()
        if self.held is not None and base_p_gripper is not None:
            end_hold = self.solids.to_board(np.asarray(base_p_gripper, dtype=float)[None])[0]
        else:
            end_hold = start_hold
        held = -1 if self.held is None else self.held
        elongation_before = self.elongation()
        belt_kernels.step(
            self._positions, self._velocities, self.edge_force, self.stuck, held, start_hold,
            end_hold, dt, parameters.substeps, self.rest_edge, self.edge_stiffness,
            self._inverse_mass, self._gravity, parameters.friction, parameters.drag,
            self.radius, self._cylinders, self._plate, parameters.self_contact)
        # The loop's damping lambda d d_dot, shared by every edge: it adds to the tension the
        # belt pulls with (on the gripper, in the reported tension), while the nodes' motion
        # is damped by backward Euler itself. (Integrated into that motion explicitly it
        # goes unstable for a few light free nodes; per edge, implicitly, it turns node
        # jitter into uneven tension round a belt that must share it.)
        # The rate is low-passed: where the belt bends sharply round a flange's rim next to
        # the gripper, or snaps into a groove on release, the solve's loop length jitters by
        # up to 2 mm from one step to the next (1 m/s), and lambda d d_dot on that raw rate
        # read 60-120 N spikes on a belt whose elastic tension was 20-29 N. The model's
        # damping was meant for (and is identified from) the loop's motion at the gripper's
        # rates, mm/s to cm/s, which a 10 ms filter passes.
        elongation = self.elongation()
        raw_rate = (elongation - elongation_before) / dt
        blend = dt / (parameters.rate_filter_time + dt)
        self.elongation_rate += blend * (raw_rate - self.elongation_rate)
        # ... and bounded: beyond the rates it is identified at, a rate is a snap's or a
        # solve's transient (2 m/s in one step where a belt stretched 18 % snapped round a
        # flange), and lambda d d_dot on it read 1000 N on 138 N of stretch.
        damped_rate = min(max(self.elongation_rate, -MAX_DAMPED_RATE), MAX_DAMPED_RATE)
        self.edge_force += parameters.damping * max(elongation, 0.0) * damped_rate
        self._held_position = end_hold
        self._update_gripper_force()

    def _update_gripper_force(self) -> None:
        if self.held is None:
            self.gripper_force = np.zeros(3)
            return
        count = len(self._positions)
        held, before, after = self.held, (self.held - 1) % count, (self.held + 1) % count
        to_after = self._positions[after] - self._positions[held]
        to_before = self._positions[before] - self._positions[held]
        board_force = (self.edge_force[held] * to_after / np.linalg.norm(to_after)
                       + self.edge_force[before] * to_before / np.linalg.norm(to_before)
                       + self._gravity * self.parameters.inertial_mass / count)
        self.gripper_force = board_force @ self._rotation.T
