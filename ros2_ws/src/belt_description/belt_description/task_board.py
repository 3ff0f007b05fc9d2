"""The WRS2020 task board's belt sub-task as data: plate, pulleys with grooves, belt.

Frames: `board` is the centre of the plate's top surface, z up out of the plate (the pulley
axes are along board z). Everything the planner, the simulation and the evaluation need
about the geometry comes from here, loaded from `config/task_board.yaml`.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from belt_description.config import ConfigReader, load_yaml
from belt_description.paths import share_file


def pose_matrix(xyz: tuple[float, ...], rpy: tuple[float, ...]) -> np.ndarray:
    """Homogeneous transform from a translation and URDF-convention roll-pitch-yaw."""
    transform = np.eye(4)
    transform[:3, :3] = pin.rpy.rpyToMatrix(*rpy)
    transform[:3, 3] = xyz
    return transform


@dataclass(frozen=True)
class Plate:
    size_x: float
    size_y: float
    thickness: float


@dataclass(frozen=True)
class Pulley:
    name: str
    board_p_center: np.ndarray  # axis foot point on the plate surface, board frame (m)
    pitch_diameter: float       # diameter of the belt's centre line when seated
    flange_diameter: float
    groove_height: float        # height of the groove's centre above the plate
    groove_width: float
    flange_thickness: float
    hub_diameter: float         # pedestal between the plate and the lower flange

    @property
    def pitch_radius(self) -> float:
        return 0.5 * self.pitch_diameter

    def root_diameter(self, belt_diameter: float) -> float:
        """Diameter of the groove bottom: the seated belt's inner side rests on it."""
        return self.pitch_diameter - belt_diameter


@dataclass(frozen=True)
class BeltSpec:
    """The belt as the task specifies it (the seated belt's geometry, not its dynamics)."""
    cross_section_diameter: float
    loop_length: float  # unstretched length of the belt's centre line


@dataclass(frozen=True)
class SeatingVia:
    """A via point of the seating motion in cylindrical coordinates about the target pulley."""
    angle: float   # rad about the axis, from the outward direction (away from the start
    #                pulley), counterclockwise seen from above (board z)
    radius: float  # m, gripper point from the axis
    height: float  # m, gripper point above the groove's mid-plane


@dataclass(frozen=True)
class SeatingMotion:
    """The scripted gripper motion that seats the belt on the target pulley (see
    config/task_board.yaml, task.seating_motion): from the grasp point in a straight line to
    the first via point, then between via points linearly in (angle, radius, height), i.e.
    along arcs round the pulley's axis; the last via point is the goal."""
    via: tuple[SeatingVia, ...]
    speed: float   # m/s of the gripper point along the path
    arc_step: float = math.radians(5.0)  # rad: longest angle between path points


@dataclass(frozen=True)
class CollisionPrimitive:
    """A box (size = full extents) or a cylinder (size = radius, length) along local z."""
    name: str
    shape: str
    size: tuple[float, ...]
    base_T_primitive: np.ndarray


@dataclass(frozen=True)
class TaskBoard:
    base_T_board: np.ndarray
    plate: Plate
    pulleys: dict[str, Pulley]
    belt: BeltSpec
    looped_on: str  # the pulley the belt starts on
    target: str     # the pulley the robot stretches it over
    board_p_grasp: np.ndarray  # gripper point holding the belt at the start, board frame
    goal_radius: float         # gripper distance from the target axis at the goal
    seating_motion: SeatingMotion

    def board_seating_path(self) -> np.ndarray:
        """The seating motion's gripper points (M, 3), board frame, on this board's target
        pulley, from the grasp point to the goal; consecutive points are joined by straight
        lines (at most `arc_step` of angle round the axis apart)."""
        motion = self.seating_motion
        via = np.array([[v.angle, v.radius, v.height] for v in motion.via])
        rows = [via[:1]]
        for before, after in zip(via[:-1], via[1:]):
            pieces = max(1, math.ceil(abs(after[0] - before[0]) / motion.arc_step - 1e-9))
            fractions = np.linspace(0.0, 1.0, pieces + 1)[1:, None]
            rows.append(before + fractions * (after - before))
        return np.vstack([self.board_p_grasp, self.board_p_about_target(np.vstack(rows))])

    def board_p_about_target(self, angle_radius_height: np.ndarray) -> np.ndarray:
        """Board-frame points (N, 3) from rows of cylindrical coordinates about the target
        pulley, as the seating motion's via points have them (`SeatingVia`: angle from the
        direction away from the start pulley, counterclockwise from above; radius from the
        axis; height above the groove's mid-plane)."""
        target = self.target_pulley
        outward = target.board_p_center[:2] - self.start_pulley.board_p_center[:2]
        heading = math.atan2(outward[1], outward[0])
        angle, radius, height = np.atleast_2d(np.asarray(angle_radius_height, float)).T
        return np.column_stack([target.board_p_center[0] + radius * np.cos(heading + angle),
                                target.board_p_center[1] + radius * np.sin(heading + angle),
                                target.groove_height + height])

    def base_seating_path(self) -> np.ndarray:
        """`board_seating_path` in the robot base frame."""
        return self.board_seating_path() @ self.base_T_board[:3, :3].T + self.base_T_board[:3, 3]

    def with_target_offset(self, board_offset_xy: np.ndarray) -> TaskBoard:
        """The same board with the target pulley moved in the plate plane (board frame, m):
        where a real cell's pulley sits when it is off its modelled place."""
        target = self.pulleys[self.target]
        moved = dataclasses.replace(target, board_p_center=target.board_p_center
                                    + np.append(np.asarray(board_offset_xy, float), 0.0))
        return dataclasses.replace(self, pulleys={**self.pulleys, self.target: moved})

    @property
    def base_p_grasp(self) -> np.ndarray:
        return self.base_T_board[:3, :3] @ self.board_p_grasp + self.base_T_board[:3, 3]

    @property
    def base_p_goal(self) -> np.ndarray:
        """Gripper point at the goal: groove plane of the target, beyond it on the centre line."""
        start, target = self.start_pulley, self.target_pulley
        outward = target.board_p_center[:2] - start.board_p_center[:2]
        outward /= np.linalg.norm(outward)
        board_p_goal = np.append(target.board_p_center[:2] + self.goal_radius * outward,
                                 target.groove_height)
        return self.base_T_board[:3, :3] @ board_p_goal + self.base_T_board[:3, 3]

    @property
    def start_pulley(self) -> Pulley:
        return self.pulleys[self.looped_on]

    @property
    def target_pulley(self) -> Pulley:
        return self.pulleys[self.target]

    def base_T_pulley(self, name: str) -> np.ndarray:
        """Pose of a pulley's groove centre (on its axis), robot base frame."""
        pulley = self.pulleys[name]
        board_T_groove = np.eye(4)
        board_T_groove[:3, 3] = pulley.board_p_center + [0.0, 0.0, pulley.groove_height]
        return self.base_T_board @ board_T_groove

    def center_distance(self) -> float:
        return float(np.linalg.norm(self.start_pulley.board_p_center[:2]
                                    - self.target_pulley.board_p_center[:2]))

    def seated_path_length(self) -> float:
        """Length of the belt's centre line seated on both pitch circles (open belt)."""
        r1, r2 = self.start_pulley.pitch_radius, self.target_pulley.pitch_radius
        c = self.center_distance()
        wrap = math.asin(abs(r1 - r2) / c)
        return (2.0 * math.sqrt(c * c - (r1 - r2) ** 2)
                + (math.pi + 2.0 * wrap) * max(r1, r2) + (math.pi - 2.0 * wrap) * min(r1, r2))

    def collision_primitives(self) -> list[CollisionPrimitive]:
        """Plate plus, per pulley, hub, lower flange, groove core and upper flange."""
        plate = self.plate
        primitives = [CollisionPrimitive(
            'plate', 'box', (plate.size_x, plate.size_y, plate.thickness),
            self.base_T_board @ pose_matrix((0.0, 0.0, -0.5 * plate.thickness), (0, 0, 0)))]
        belt_diameter = self.belt.cross_section_diameter
        for pulley in self.pulleys.values():
            groove_low = pulley.groove_height - 0.5 * pulley.groove_width
            groove_high = pulley.groove_height + 0.5 * pulley.groove_width
            flange_radius = 0.5 * pulley.flange_diameter
            # (part, radius, bottom z, top z) in the board frame, stacked along the axis.
            parts = [
                ('hub', 0.5 * pulley.hub_diameter, 0.0, groove_low - pulley.flange_thickness),
                ('lower_flange', flange_radius, groove_low - pulley.flange_thickness, groove_low),
                ('groove', 0.5 * pulley.root_diameter(belt_diameter), groove_low, groove_high),
                ('upper_flange', flange_radius, groove_high, groove_high + pulley.flange_thickness),
            ]
            for part, radius, bottom, top in parts:
                center = pulley.board_p_center + [0.0, 0.0, 0.5 * (bottom + top)]
                primitives.append(CollisionPrimitive(
                    f'{pulley.name}_pulley_{part}', 'cylinder', (radius, top - bottom),
                    self.base_T_board @ pose_matrix(tuple(center), (0, 0, 0))))
        return primitives


def _read_pulley(reader: ConfigReader, name: str) -> Pulley:
    section = reader.section(name)
    center = section.vector('center_xy', 2)
    pulley = Pulley(
        name=name,
        board_p_center=np.array([center[0], center[1], 0.0]),
        pitch_diameter=section.number('pitch_diameter', positive=True, maximum=0.5),
        flange_diameter=section.number('flange_diameter', positive=True, maximum=0.5),
        groove_height=section.number('groove_height', positive=True, maximum=0.3),
        groove_width=section.number('groove_width', positive=True, maximum=0.05),
        flange_thickness=section.number('flange_thickness', positive=True, maximum=0.05),
        hub_diameter=section.number('hub_diameter', positive=True, maximum=0.5),
    )
    section.finish()
    if pulley.flange_diameter <= pulley.pitch_diameter:
        raise section.error('flange_diameter', f'must exceed pitch_diameter '
                            f'({pulley.pitch_diameter}) or the groove holds nothing')
    if pulley.groove_height - 0.5 * pulley.groove_width - pulley.flange_thickness <= 0.0:
        raise section.error('groove_height', 'puts the lower flange below the plate')
    return pulley


def _read_seating_motion(task: ConfigReader, goal_radius: float,
                         target: Pulley) -> SeatingMotion:
    section = task.section('seating_motion')
    speed = section.number('speed', positive=True, maximum=0.5)
    via = []
    for index, (angle, radius, height) in enumerate(section.vector_list('via', 3)):
        if not -2.0 * math.pi <= angle <= 2.0 * math.pi:
            raise section.error(f'via[{index}]', f'angle {angle} rad is beyond one turn')
        if not 0.5 * target.flange_diameter < radius <= 0.2:
            raise section.error(f'via[{index}]', f'radius {radius} m must lie outside the '
                                f'{target.name} pulley\'s flange and within 0.2 m')
        if not -0.5 * target.groove_width < height <= 0.2:
            raise section.error(f'via[{index}]', f'height {height} m must be above the '
                                f'groove\'s bottom face and within 0.2 m')
        via.append(SeatingVia(angle, radius, height))
    section.finish()
    last = via[-1]
    if abs(last.angle) > 1e-9 or abs(last.radius - goal_radius) > 1e-9 or abs(last.height) > 1e-9:
        raise section.error('via', f'must end at the goal [0, goal_radius ({goal_radius}), 0], '
                            f'got {[last.angle, last.radius, last.height]}')
    return SeatingMotion(tuple(via), speed)


def load_task_board(path: Path | str | None = None) -> TaskBoard:
    """Load and validate the task board; default: the installed config/task_board.yaml."""
    reader = load_yaml(path or share_file('config', 'task_board.yaml'))

    board = reader.section('board')
    pose = board.section('base_T_board')
    base_T_board = pose_matrix(pose.vector('xyz', 3, minimum=-2.0, maximum=2.0),
                               pose.vector('rpy', 3, minimum=-math.pi, maximum=math.pi))
    pose.finish()
    plate_reader = board.section('plate')
    plate = Plate(size_x=plate_reader.number('size_x', positive=True, maximum=2.0),
                  size_y=plate_reader.number('size_y', positive=True, maximum=2.0),
                  thickness=plate_reader.number('thickness', positive=True, maximum=0.1))
    plate_reader.finish()
    board.finish()

    pulleys_reader = reader.section('pulleys')
    pulleys = {name: _read_pulley(pulleys_reader, name) for name in pulleys_reader.keys()}
    pulleys_reader.finish()
    if len(pulleys) < 2:
        raise reader.error('pulleys', f'needs two pulleys, got {len(pulleys)}')

    belt_reader = reader.section('belt')
    belt = BeltSpec(
        cross_section_diameter=belt_reader.number('cross_section_diameter', positive=True,
                                                  maximum=0.02),
        loop_length=belt_reader.number('loop_length', positive=True, maximum=5.0))
    belt_reader.finish()

    task = reader.section('task')
    looped_on = task.string('looped_on', choices=pulleys)
    target = task.string('target', choices=pulleys)
    if target == looped_on:
        raise task.error('target', f'must differ from looped_on ({looped_on!r})')
    board_p_grasp = np.array(task.vector('grasp_point', 3, minimum=-1.0, maximum=1.0))
    goal_radius = task.number('goal_radius', positive=True, maximum=0.2)
    if goal_radius <= 0.5 * pulleys[target].flange_diameter:
        raise task.error('goal_radius', f'puts the gripper inside the {target} pulley\'s '
                         f'flange (radius {0.5 * pulleys[target].flange_diameter} m)')
    seating_motion = _read_seating_motion(task, goal_radius, pulleys[target])
    task.finish()
    reader.finish()

    task_board = TaskBoard(base_T_board, plate, pulleys, belt, looped_on, target,
                           board_p_grasp, goal_radius, seating_motion)
    start, goal = task_board.start_pulley, task_board.target_pulley
    clearance = 0.5 * (start.flange_diameter + goal.flange_diameter)
    if task_board.center_distance() <= clearance:
        raise reader.error(f'pulleys.{target}.center_xy',
                           f'centre distance {task_board.center_distance():.4f} m lets the '
                           f'flanges overlap (needs > {clearance:.4f} m)')
    seated = task_board.seated_path_length()
    if not 0.9 * seated < belt.loop_length < seated:
        raise reader.error('belt.loop_length',
                           f'{belt.loop_length} m must be a little shorter than the seated '
                           f'path ({seated:.4f} m) so the seated belt is in tension')
    return task_board
