"""The simulator's domain objects built from node `sim`'s parameters (no rclpy); the
parameters are declared in parameters/sim.yaml."""

from __future__ import annotations

import dataclasses

from belt_common.parameter_schema import Params
from belt_description.config import ConfigError
from sim_bridge.truth import Randomisation
from sim_bridge.world import SensorNoise

PACKAGE, NODE = 'sim_bridge', 'sim'


def randomisation(params: Params) -> Randomisation:
    """The truth's spreads: each field of Randomisation that is a parameter of the node (the
    top-level parameters of the same names), the model's defaults for the others."""
    values = params.flat()
    try:
        return Randomisation(**{field.name: values[field.name]
                                for field in dataclasses.fields(Randomisation)
                                if field.name in values})
    except ValueError as error:  # spreads that are each in range but together are not
        raise ConfigError('sim parameters', 'randomisation', str(error)) from error


def sensor_noise(params: Params) -> SensorNoise:
    return SensorNoise(force=params.force_noise, torque=params.torque_noise)


def checked(params: Params) -> Params:
    """`params` if the truth's spreads are consistent together, else a ConfigError."""
    randomisation(params)
    return params
