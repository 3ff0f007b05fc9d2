"""The controller's domain objects built from its parameters (no rclpy).

Node `hybrid_controller`'s parameters are declared in its schema,
parameters/hybrid_controller.yaml; the pure core takes these objects, built from the
validated `Params` in one place each.
"""

from __future__ import annotations

import numpy as np

from belt_common.parameter_schema import Params
from belt_description.config import ConfigError
from hybrid_controller.control_law import ControlGains, Payload
from hybrid_controller.safety import SafetyLimits

PACKAGE, NODE = 'hybrid_controller', 'hybrid_controller'


def control_gains(params: Params) -> ControlGains:
    return ControlGains(
        selection=np.array(params.task.selection, dtype=float),
        mass=np.array(params.admittance.mass), damping=np.array(params.admittance.damping),
        stiffness=np.array(params.admittance.stiffness),
        force_kp=np.array(params.force.kp), force_ki=np.array(params.force.ki),
        force_integral_limit=params.force.integral_limit,
        position_gain=params.motion.position_gain,
        orientation_gain=params.motion.orientation_gain,
        max_linear_speed=params.motion.max_linear_speed,
        max_angular_speed=params.motion.max_angular_speed,
        max_compliant_offset=params.admittance.max_offset,
        ik_damping=params.motion.ik_damping, wrench_cutoff_hz=params.sensor.cutoff_hz)


def safety_limits(params: Params) -> SafetyLimits:
    return SafetyLimits(wrench_limit=np.array(params.safety.wrench_limit),
                        joint_state_timeout=params.safety.joint_state_timeout,
                        wrench_timeout=params.safety.wrench_timeout,
                        max_reference_jump=params.safety.max_reference_jump)


def payload(params: Params) -> Payload:
    return Payload(mass=params.sensor.payload_mass,
                   center_of_mass=np.array(params.sensor.payload_com))


def guidance_topic(params: Params) -> str | None:
    """The guidance handle's topic (None: the admittance acts on the wrist wrench)."""
    return None if params.topics.guidance == 'none' else params.topics.guidance


def checked(params: Params) -> Params:
    """`params` if the gains and limits they make are consistent, else a ConfigError."""
    try:
        control_gains(params)
        safety_limits(params)
    except ValueError as error:
        raise ConfigError('hybrid_controller parameters', 'gains', str(error)) from error
    return params
