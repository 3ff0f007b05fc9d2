"""The planner's configuration: config/planner.yaml as validated dataclasses (no rclpy).

Every scalar setting has a dotted name (`force.upper`) and a range in `SCALAR_RANGES`; the
node declares each as a ROS parameter with that range and the file's value as default,
so a setting can come from the file, a parameter file or `-p force.upper:=25.0` alike.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from belt_description.config import ConfigError, ConfigReader, load_yaml
from belt_description.paths import share_file
from belt_planner.belt_model import HuntCrossley
from belt_planner.trajopt import SolverSettings

# name: (minimum, maximum, is_integer, description)
SCALAR_RANGES: dict[str, tuple[float, float, bool, str]] = {
    'path.timesteps': (3, 500, True, 'joint configurations per path (T)'),
    'path.nominal_duration': (0.5, 120.0, False, 's, path duration unless the velocity '
                              'limit needs longer'),
    'path.velocity_scale': (0.01, 1.0, False, 'fraction of the joint velocity limits'),
    'path.length_weight': (1e-3, 1e9, False, 'weight of the joint path length cost'),
    'force.lower': (0.0, 500.0, False, 'N, least belt force along the path'),
    'force.upper': (0.0, 500.0, False, 'N, largest belt force along the path'),
    'hunt_crossley.k': (1e-6, 1e9, False, 'N/m^beta, Hunt-Crossley stiffness'),
    'hunt_crossley.beta': (0.1, 5.0, False, 'Hunt-Crossley exponent'),
    'hunt_crossley.lam': (-1e9, 1e9, False, 'N s/m^(beta+1), Hunt-Crossley damping'),
    'collision.d_safe': (0.0, 0.1, False, 'm, clearance kept to the board'),
    'collision.d_check': (0.0, 0.5, False, 'm, pairs closer than this are linearised'),
    'orientation.max_tilt': (0.0, 1.5, False, 'rad, tool z axis from straight down'),
    'tolerances.waypoint': (1e-6, 0.05, False, 'm'),
    'tolerances.goal': (1e-6, 0.05, False, 'm'),
    'tolerances.force': (1e-6, 50.0, False, 'N'),
    'tolerances.collision': (1e-6, 0.05, False, 'm'),
    'tolerances.tilt': (1e-6, 0.5, False, 'sine of the tilt'),
    'solver.trust_box': (1e-4, 3.0, False, 'rad, initial trust region half-width'),
    'solver.min_trust_box': (1e-8, 0.1, False, 'rad'),
    'solver.improve_ratio': (0.01, 0.99, False, 'accept steps above this true/model ratio'),
    'solver.trust_shrink': (0.01, 0.99, False, ''),
    'solver.trust_expand': (1.01, 10.0, False, ''),
    'solver.initial_penalty': (1e-3, 1e6, False, 'mu0'),
    'solver.penalty_scale': (1.01, 1e3, False, 'mu <- scale * mu'),
    'solver.max_penalty_increases': (0, 20, True, ''),
    'solver.max_iterations': (1, 1000, True, 'QP solves per penalty level'),
    'solver.min_approx_improve': (1e-12, 1.0, False, ''),
    'batch.count': (1, 100000, True, 'paths per batch'),
    'batch.seed': (0, 2 ** 31 - 1, True, 'seed of the waypoint randomisation'),
    'batch.workers': (1, 64, True, 'worker processes'),
    'batch.spread_x': (0.0, 0.1, False, 'm, waypoint perturbation half-range'),
    'batch.spread_y': (0.0, 0.1, False, 'm'),
    'batch.spread_z': (0.0, 0.1, False, 'm'),
    'batch.force_min_fraction': (0.0, 1.0, False, 'of the force band'),
    'batch.force_max_fraction': (0.0, 1.0, False, 'of the force band'),
}
STRING_SETTINGS = {'batch.output_dir': 'directory that receives batch bags'}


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


def default_config_path() -> Path:
    return share_file('config', 'planner.yaml', package='belt_planner')


def read_settings(path: Path | str | None = None
                  ) -> tuple[dict[str, float | int | str], tuple[Waypoint, ...]]:
    """The file's scalar settings by dotted name, and its waypoints."""
    path = Path(path) if path is not None else default_config_path()
    reader = load_yaml(path)
    values: dict[str, float | int | str] = {}
    sections: dict[str, ConfigReader] = {}
    for name, (minimum, maximum, is_integer, _) in SCALAR_RANGES.items():
        section_name, key = name.split('.')
        section = sections.setdefault(section_name, reader.section(section_name))
        values[name] = (section.integer(key, minimum=int(minimum), maximum=int(maximum))
                        if is_integer else section.number(key, minimum=minimum, maximum=maximum))
    for name in STRING_SETTINGS:
        section_name, key = name.split('.')
        values[name] = sections.setdefault(section_name, reader.section(section_name)).string(key)
    for section in sections.values():
        section.finish()
    waypoints = []
    raw = reader.raw('waypoints')
    if not isinstance(raw, list) or not raw:
        raise reader.error('waypoints', 'must be a non-empty list of {fraction, board_xyz}')
    for index, item in enumerate(raw):
        entry = ConfigReader(path, item if isinstance(item, dict) else {},
                             f'waypoints[{index}].')
        waypoints.append(Waypoint(
            fraction=entry.number('fraction', minimum=0.01, maximum=0.99),
            board_xyz=np.array(entry.vector('board_xyz', 3, minimum=-1.0, maximum=1.0))))
        entry.finish()
    fractions = [w.fraction for w in waypoints]
    if fractions != sorted(fractions) or len(set(fractions)) != len(fractions):
        raise reader.error('waypoints', f'fractions must strictly increase, got {fractions}')
    reader.finish()
    return values, tuple(waypoints)


def build_config(values: dict[str, float | int | str], waypoints: tuple[Waypoint, ...],
                 source: str = 'planner settings') -> PlannerConfig:
    """Validate settings by dotted name (ranges and relations) into a PlannerConfig."""
    def problem(name: str, text: str) -> ConfigError:
        return ConfigError(source, name, text)

    for name, (minimum, maximum, is_integer, _) in SCALAR_RANGES.items():
        value = values[name]
        if not minimum <= value <= maximum or value != value:
            raise problem(name, f'must be in [{minimum}, {maximum}], got {value}')
    if values['force.lower'] > values['force.upper']:
        raise problem('force.lower', f'{values["force.lower"]} N exceeds force.upper '
                      f'({values["force.upper"]} N)')
    if values['collision.d_check'] <= values['collision.d_safe']:
        raise problem('collision.d_check', 'must exceed collision.d_safe')
    if values['batch.force_min_fraction'] > values['batch.force_max_fraction']:
        raise problem('batch.force_min_fraction', 'exceeds batch.force_max_fraction')
    solver_keys = [name.split('.')[1] for name in SCALAR_RANGES if name.startswith('solver.')]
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
        solver=solver, waypoints=waypoints,
        batch=BatchSettings(
            count=int(values['batch.count']), seed=int(values['batch.seed']),
            workers=int(values['batch.workers']),
            spread=np.array([values['batch.spread_x'], values['batch.spread_y'],
                             values['batch.spread_z']], dtype=float),
            force_fractions=(float(values['batch.force_min_fraction']),
                             float(values['batch.force_max_fraction'])),
            output_dir=str(values['batch.output_dir'])))


def load_planner_config(path: Path | str | None = None,
                        overrides: dict[str, float | int | str] | None = None) -> PlannerConfig:
    values, waypoints = read_settings(path)
    unknown = set(overrides or {}) - set(values)
    if unknown:
        raise ConfigError(path or default_config_path(), sorted(unknown)[0], 'unknown setting')
    values.update(overrides or {})
    return build_config(values, waypoints, str(path or default_config_path()))
