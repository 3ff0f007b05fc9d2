"""The simulated person's model settings built from node `simulated_operator`'s
parameters (no rclpy); the parameters are declared in parameters/simulated_operator.yaml."""

from __future__ import annotations

import dataclasses

from belt_common.parameter_schema import Params
from belt_description.config import ConfigError
from hybrid_controller.operator_model import OperatorSettings

PACKAGE, NODE = 'hybrid_controller', 'simulated_operator'


def operator_settings(params: Params) -> OperatorSettings:
    """The person's dynamics: each field of OperatorSettings that is a parameter of the node
    (the top-level parameters of the same names), the model's defaults for the others."""
    values = params.flat()
    try:
        return OperatorSettings(**{field.name: values[field.name]
                                   for field in dataclasses.fields(OperatorSettings)
                                   if field.name in values})
    except ValueError as error:
        raise ConfigError('simulated_operator parameters', 'person', str(error)) from error


def checked(params: Params) -> Params:
    """`params` if the person they describe is consistent, else a ConfigError."""
    operator_settings(params)
    return params
