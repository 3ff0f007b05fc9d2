"""The planner's domain objects built from node `planner`'s parameters (no rclpy).

The parameters (dotted names such as `force.upper`, with ranges and descriptions) are
declared in parameters/planner.yaml; node `planner` declares them as ROS parameters, and
`load_planner_params` reads the same ones without a node (the schema's defaults, a
parameter file, overrides). The planner's core reads the `Params` itself
(`params.force.upper`, `params.tolerances.goal`); the objects below are the models it
needs built from them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from belt_common.parameter_schema import Params, load_params
from belt_description.config import ConfigError
from belt_planner.belt_model import HuntCrossley
from belt_planner.trajopt import SolverSettings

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


def via_tolerance(params: Params) -> ViaTolerance:
    waypoints = params.waypoints
    return ViaTolerance(angle=waypoints.angle_tolerance, radius=waypoints.radius_tolerance,
                        height=waypoints.height_tolerance)


def hunt_crossley(params: Params) -> HuntCrossley:
    return HuntCrossley(**params.hunt_crossley.flat())


def solver_settings(params: Params) -> SolverSettings:
    """The solver's settings: the `solver.*` parameters, SolverSettings' defaults for the
    others (OSQP's)."""
    return SolverSettings(**params.solver.flat())


def checked(params: Params, source: Path | str = 'planner parameters') -> Params:
    """`params` if they agree with one another (the force band, the collision distances,
    the solver's and the belt model's own checks), else a ConfigError naming `source`."""
    def problem(name: str, text: str) -> ConfigError:
        return ConfigError(source, name, text)

    if params.force.lower > params.force.upper:
        raise problem('force.lower', f'{params.force.lower} N exceeds force.upper '
                      f'({params.force.upper} N)')
    if params.collision.d_check <= params.collision.d_safe:
        raise problem('collision.d_check', 'must exceed collision.d_safe')
    for name, build in (('solver', solver_settings), ('hunt_crossley', hunt_crossley)):
        try:
            build(params)
        except ValueError as error:
            raise problem(name, str(error)) from error
    return params


def load_planner_params(path: Path | str | None = None,
                        overrides: dict[str, Any] | None = None) -> Params:
    """The planner's parameters without a node: the schema's defaults, parameter file
    `path`'s entries for node `planner` (if given), then `overrides` by dotted name."""
    return checked(load_params(PACKAGE, NODE, overrides, path),
                   path if path is not None else 'planner parameters')
