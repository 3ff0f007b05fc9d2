"""The planner's configuration as validated dataclasses (no rclpy).

Every setting has a dotted name (`force.upper`) and a range in `SETTINGS`; node `planner`
declares each as a ROS parameter, with the installed parameter file config/planner.yaml as
defaults, so a setting can come from that file, a `--params-file` or `-p force.upper:=25.0`
alike; `load_planner_config` reads the same file without a node.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from belt_description.config import ConfigError, Setting, check_setting, load_node_settings
from belt_planner.belt_model import HuntCrossley
from belt_planner.trajopt import SolverSettings

# Every setting by dotted name: YAML section.key and ROS parameter alike.
# Where a node's batch starts. `current`: /joint_states, which a robot holding the belt
# moves by micrometres from moment to moment; `home`: the robot's home configuration.
BATCH_STARTS = ('current', 'home')
SETTINGS: dict[str, Setting] = {
    'path.timesteps': Setting('int', 3, 500, 'joint configurations per path (T)'),
    'path.nominal_duration': Setting('float', 0.5, 120.0, 's, path duration unless the '
                                     'velocity limit needs longer'),
    'path.velocity_scale': Setting('float', 0.01, 1.0, 'fraction of the joint velocity limits'),
    'path.length_weight': Setting('float', 1e-3, 1e9, 'weight of the joint path length cost'),
    'force.lower': Setting('float', 0.0, 500.0, 'N, least belt force along the path'),
    'force.upper': Setting('float', 0.0, 500.0, 'N, largest belt force along the path'),
    'hunt_crossley.k': Setting('float', 1e-6, 1e9, 'N/m^beta, Hunt-Crossley stiffness'),
    'hunt_crossley.beta': Setting('float', 0.1, 5.0, 'Hunt-Crossley exponent'),
    'hunt_crossley.lam': Setting('float', -1e9, 1e9, 'N s/m^(beta+1), Hunt-Crossley damping'),
    'collision.d_safe': Setting('float', 0.0, 0.1, 'm, clearance kept to the board'),
    'collision.d_check': Setting('float', 0.0, 0.5, 'm, pairs closer than this are linearised'),
    'orientation.max_tilt': Setting('float', 0.0, 1.5, 'rad, tool z axis from straight down'),
    'tolerances.waypoint': Setting('float', 1e-6, 0.05, 'm a returned path may miss a '
                                   'waypoint by'),
    'tolerances.goal': Setting('float', 1e-6, 0.05, 'm a returned path may miss the goal by'),
    'tolerances.force': Setting('float', 1e-6, 50.0, 'N a returned path may leave the band by'),
    'tolerances.collision': Setting('float', 1e-6, 0.05, 'm a returned path may come inside '
                                    'd_safe by'),
    'tolerances.tilt': Setting('float', 1e-6, 0.5, 'sine of the tilt'),
    'solver.trust_box': Setting('float', 1e-4, 3.0, 'rad, initial trust region half-width'),
    'solver.min_trust_box': Setting('float', 1e-8, 0.1, 'rad, the trust box below which it '
                                     'stops'),
    'solver.improve_ratio': Setting('float', 0.01, 0.99, 'accept above this true/model ratio'),
    'solver.trust_shrink': Setting('float', 0.01, 0.99, 'trust box factor after a rejected '
                                   'step'),
    'solver.trust_expand': Setting('float', 1.01, 10.0, 'trust box factor after an accepted '
                                   'step'),
    'solver.initial_penalty': Setting('float', 1e-3, 1e6, 'first penalty weight (mu0)'),
    'solver.penalty_scale': Setting('float', 1.01, 1e3, 'penalty raise factor (mu <- scale mu)'),
    'solver.max_penalty_increases': Setting('int', 0, 20, 'penalty raises before giving up'),
    'solver.max_iterations': Setting('int', 1, 1000, 'QP solves per penalty level'),
    'solver.min_approx_improve': Setting('float', 1e-12, 1.0, 'convergence: least model '
                                         'improvement worth another step'),
    'batch.count': Setting('int', 1, 100000, 'paths per batch'),
    'batch.seed': Setting('int', 0, 2 ** 31 - 1, 'seed of the waypoint randomisation'),
    'batch.workers': Setting('int', 1, 64, 'worker processes'),
    'batch.output_dir': Setting('str', description='directory that receives batch bags'),
    'batch.start': Setting('str', choices=BATCH_STARTS,
                           description="where `~/generate`'s paths start: the robot's current "
                           "configuration, or its home (the task's start, the same to the bit "
                           "in every run)"),
    'waypoints.angle_tolerance': Setting('float', 0.0, 0.5, 'rad, how far round the target '
                                         'pulley a waypoint may lie from its seating via point'),
    'waypoints.radius_tolerance': Setting('float', 0.0, 0.01, 'm, how far from the via point '
                                          'radially (from the target axis)'),
    'waypoints.height_tolerance': Setting('float', 0.0, 0.01, 'm, how far from the via point '
                                          'in height (above the groove plane)'),
}
PACKAGE, NODE = 'belt_planner', 'planner'


@dataclass(frozen=True)
class ViaTolerance:
    """The box about each seating via point (cylindrical coordinates about the target
    pulley) in which its waypoint may lie: a batch path draws it there, a plan takes the
    point of the box nearest the via point that the belt model can pass in tension."""
    angle: float    # rad
    radius: float   # m
    height: float   # m

    @property
    def half_widths(self) -> np.ndarray:
        return np.array([self.angle, self.radius, self.height])


@dataclass(frozen=True)
class Tolerances:
    waypoint: float
    goal: float
    force: float
    collision: float
    tilt: float


@dataclass(frozen=True)
class BatchSettings:
    count: int
    seed: int
    workers: int
    output_dir: str
    start: str  # one of BATCH_STARTS


@dataclass(frozen=True)
class PlannerConfig:
    timesteps: int
    nominal_duration: float
    velocity_scale: float
    length_weight: float
    force_lower: float
    force_upper: float
    hunt_crossley: HuntCrossley
    d_safe: float
    d_check: float
    max_tilt: float
    tolerances: Tolerances
    solver: SolverSettings
    via_tolerance: ViaTolerance
    batch: BatchSettings


def build_config(values: dict[str, float | int | str | list],
                 source: str = 'planner settings') -> PlannerConfig:
    """Validate settings by dotted name (ranges and relations) into a PlannerConfig."""
    def problem(name: str, text: str) -> ConfigError:
        return ConfigError(source, name, text)

    values = {name: check_setting(source, name, setting, values[name])
              for name, setting in SETTINGS.items()}
    if values['force.lower'] > values['force.upper']:
        raise problem('force.lower', f'{values["force.lower"]} N exceeds force.upper '
                      f'({values["force.upper"]} N)')
    if values['collision.d_check'] <= values['collision.d_safe']:
        raise problem('collision.d_check', 'must exceed collision.d_safe')
    solver_keys = [name.split('.')[1] for name in SETTINGS if name.startswith('solver.')]
    try:
        solver = SolverSettings(**{key: values[f'solver.{key}'] for key in solver_keys})
        hunt_crossley = HuntCrossley(k=float(values['hunt_crossley.k']),
                                     beta=float(values['hunt_crossley.beta']),
                                     lam=float(values['hunt_crossley.lam']))
    except ValueError as error:
        raise problem('solver' if 'trust' in str(error) or 'penalty' in str(error)
                      else 'hunt_crossley', str(error)) from error
    return PlannerConfig(
        timesteps=int(values['path.timesteps']),
        nominal_duration=float(values['path.nominal_duration']),
        velocity_scale=float(values['path.velocity_scale']),
        length_weight=float(values['path.length_weight']),
        force_lower=float(values['force.lower']), force_upper=float(values['force.upper']),
        hunt_crossley=hunt_crossley,
        d_safe=float(values['collision.d_safe']), d_check=float(values['collision.d_check']),
        max_tilt=float(values['orientation.max_tilt']),
        tolerances=Tolerances(**{key: float(values[f'tolerances.{key}'])
                                 for key in ('waypoint', 'goal', 'force', 'collision', 'tilt')}),
        solver=solver,
        via_tolerance=ViaTolerance(**{key: float(values[f'waypoints.{key}_tolerance'])
                                      for key in ('angle', 'radius', 'height')}),
        batch=BatchSettings(
            count=int(values['batch.count']), seed=int(values['batch.seed']),
            workers=int(values['batch.workers']),
            output_dir=str(values['batch.output_dir']), start=str(values['batch.start'])))


def load_planner_config(path: Path | str | None = None,
                        overrides: dict[str, float | int | str | list] | None = None
                        ) -> PlannerConfig:
    """The planner's configuration without a node: the installed parameter file (or
    `path`, in the same format) with `overrides` by dotted name."""
    values = load_node_settings(PACKAGE, NODE, SETTINGS, overrides, path)
    return build_config(values, str(path or 'planner parameters'))
