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
    'batch.spread_x': Setting('float', 0.0, 0.1, 'm, waypoint perturbation half-range'),
    'batch.spread_y': Setting('float', 0.0, 0.1, 'm'),
    'batch.spread_z': Setting('float', 0.0, 0.1, 'm'),
    'batch.force_min_fraction': Setting('float', 0.0, 1.0, 'of the force band'),
    'batch.force_max_fraction': Setting('float', 0.0, 1.0, 'of the force band'),
    'batch.output_dir': Setting('str', description='directory that receives batch bags'),
    'waypoints.fractions': Setting('float[]', 0.01, 0.99, 'fraction of the path at which each '
                                   'via point is reached, strictly increasing'),
    'waypoints.board_xyz': Setting('float[]', -1.0, 1.0, 'm, gripper via points in the board '
                                   'frame, x y z of each in turn'),
}
PACKAGE, NODE = 'belt_planner', 'planner'


@dataclass(frozen=True)
class Waypoint:
    fraction: float          # of the path, in (0, 1)
    board_xyz: np.ndarray    # gripper point, board frame (m)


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
    spread: np.ndarray                 # (3,) m
    force_fractions: tuple[float, float]
    output_dir: str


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
    waypoints: tuple[Waypoint, ...]
    batch: BatchSettings


def read_waypoints(values: dict, source: str) -> tuple[Waypoint, ...]:
    fractions, flat = values['waypoints.fractions'], values['waypoints.board_xyz']
    if not fractions or len(flat) != 3 * len(fractions):
        raise ConfigError(source, 'waypoints.board_xyz', f'must hold 3 numbers for each of the '
                          f'{len(fractions)} fractions, got {len(flat)}')
    if list(fractions) != sorted(fractions) or len(set(fractions)) != len(fractions):
        raise ConfigError(source, 'waypoints.fractions', f'must strictly increase, got '
                          f'{list(fractions)}')
    return tuple(Waypoint(fraction=float(fraction), board_xyz=np.array(flat[3 * i:3 * i + 3]))
                 for i, fraction in enumerate(fractions))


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
    if values['batch.force_min_fraction'] > values['batch.force_max_fraction']:
        raise problem('batch.force_min_fraction', 'exceeds batch.force_max_fraction')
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
        solver=solver, waypoints=read_waypoints(values, source),
        batch=BatchSettings(
            count=int(values['batch.count']), seed=int(values['batch.seed']),
            workers=int(values['batch.workers']),
            spread=np.array([values['batch.spread_x'], values['batch.spread_y'],
                             values['batch.spread_z']], dtype=float),
            force_fractions=(float(values['batch.force_min_fraction']),
                             float(values['batch.force_max_fraction'])),
            output_dir=str(values['batch.output_dir'])))


def load_planner_config(path: Path | str | None = None,
                        overrides: dict[str, float | int | str | list] | None = None
                        ) -> PlannerConfig:
    """The planner's configuration without a node: the installed parameter file (or
    `path`, in the same format) with `overrides` by dotted name."""
    values = load_node_settings(PACKAGE, NODE, SETTINGS, overrides, path)
    return build_config(values, str(path or 'planner parameters'))
