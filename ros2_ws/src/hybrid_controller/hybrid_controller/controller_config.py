"""The controller's configuration as validated settings (no rclpy): the parameters of node
`hybrid_controller`, whose defaults are the installed config/hybrid_controller.yaml."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from belt_description.config import ConfigError, Setting, check_setting, load_node_settings
from hybrid_controller.control_law import ControlGains, Payload
from hybrid_controller.safety import SafetyLimits

REFERENCE_TYPES = ('trajectory', 'path')
PACKAGE, NODE = 'hybrid_controller', 'hybrid_controller'
SETTINGS: dict[str, Setting] = {
    'loop.rate_hz': Setting('float', 50.0, 1000.0, 'control loop rate (Hz)', read_only=True),
    'loop.realtime_priority': Setting('int', 0, 98, 'SCHED_FIFO priority of the loop thread; '
                                      'the node\'s other threads just below (0: normal '
                                      'scheduling)', read_only=True),
    'loop.cpu': Setting('int', -1, 1023, 'CPU the loop thread runs on, the node\'s other '
                        'threads kept off it (-1: any)', read_only=True),
    'loop.cpu_dma_latency_us': Setting('int', -1, 100000, 'wake-up latency (us) requested '
                                       'of every CPU while the node runs, through '
                                       '/dev/cpu_dma_latency (-1: no request)',
                                       read_only=True),
    'loop.state_divider': Setting('int', 1, 100, 'publish tool pose and correction every '
                                  'Nth cycle'),
    'loop.auto_start': Setting('bool', description='follow each new reference on arrival'),
    'loop.require_wrench': Setting('bool', description='hold while the wrench is stale'),
    'loop.tare_on_start': Setting('bool', description='take the wrench bias at each start'),
    'topics.reference': Setting('str', description='reference topic', read_only=True),
    'topics.reference_type': Setting('str', description='trajectory (JointTrajectory) or path '
                                     '(nav_msgs/Path)', read_only=True,
                                     choices=REFERENCE_TYPES),
    'topics.wrench': Setting('str', description='wrist WrenchStamped topic', read_only=True),
    'topics.guidance': Setting('str', description="guidance handle WrenchStamped topic the "
                               "admittance acts on ('none': the wrist wrench)", read_only=True),
    'task.selection': Setting('int[3]', 0, 1, '1 = position axis, 0 = force axis (x, y, z)'),
    'task.force_setpoint': Setting('float[3]', -200.0, 200.0, 'N on the force axes'),
    'admittance.mass': Setting('float[3]', 0.01, 1000.0, 'admittance mass per axis (kg)'),
    'admittance.damping': Setting('float[3]', 0.01, 1e5, 'admittance damping per axis (N s/m)'),
    'admittance.stiffness': Setting('float[3]', 0.0, 1e6, 'admittance stiffness per axis (N/m; '
                                    '0: a person moves the tool freely)'),
    'admittance.max_offset': Setting('float', 1e-4, 0.5, 'largest compliant offset from the '
                                     'reference (m)'),
    'force.kp': Setting('float[3]', 0.0, 1.0, 'force regulation, proportional (m/s per N)'),
    'force.ki': Setting('float[3]', 0.0, 10.0, 'force regulation, integral (m/s per N s)'),
    'force.integral_limit': Setting('float', 1e-3, 1e3, 'clamp of the force integral (N s)'),
    'motion.position_gain': Setting('float', 0.1, 1000.0, 'tool position tracking gain (1/s)'),
    'motion.orientation_gain': Setting('float', 0.1, 1000.0, 'tool orientation tracking gain '
                                       '(1/s)'),
    'motion.max_linear_speed': Setting('float', 1e-3, 2.0, 'largest tool speed (m/s)'),
    'motion.max_angular_speed': Setting('float', 1e-3, 6.0, 'largest tool angular speed '
                                        '(rad/s)'),
    'motion.ik_damping': Setting('float', 1e-6, 1.0, 'damped least-squares damping of the '
                                 'velocity IK'),
    'sensor.cutoff_hz': Setting('float', 0.1, 250.0, 'wrench low-pass cutoff (Hz)'),
    'sensor.payload_mass': Setting('float', 0.0, 20.0, 'kg below the sensor'),
    'sensor.payload_com': Setting('float[3]', -0.5, 0.5, 'centre of mass of the payload below '
                                  'the sensor (m, sensor frame)'),
    'safety.joint_state_timeout': Setting('float', 0.001, 1.0, 'hold when the joint state is '
                                          'older (s)'),
    'safety.wrench_timeout': Setting('float', 0.001, 1.0, 'hold when the wrench is older (s)'),
    'safety.wrench_limit': Setting('float[6]', 0.1, 1000.0, 'hold beyond this wrist force and '
                                   'torque (N, N m)'),
    'safety.max_reference_jump': Setting('float', 1e-4, 1.0, 'hold on a reference step larger '
                                         'than this in one cycle (m)'),
}


@dataclass(frozen=True)
class ControllerConfig:
    rate_hz: float
    realtime_priority: int        # SCHED_FIFO priority of the loop thread, 0 = none
    cpu: int                      # the loop thread's CPU, -1 = any
    cpu_dma_latency_us: int       # PM QoS request while running, -1 = none
    state_divider: int
    auto_start: bool
    require_wrench: bool
    tare_on_start: bool
    reference_topic: str
    reference_type: str           # 'trajectory' or 'path'
    wrench_topic: str
    guidance_topic: str | None    # None: the admittance acts on the wrist wrench
    force_setpoint: np.ndarray
    gains: ControlGains
    payload: Payload
    safety: SafetyLimits


def build_config(values: dict[str, Any], source: str = 'controller settings'
                 ) -> ControllerConfig:
    values = {name: check_setting(source, name, setting, values[name])
              for name, setting in SETTINGS.items()}
    try:
        gains = ControlGains(
            selection=np.array(values['task.selection'], dtype=float),
            mass=np.array(values['admittance.mass']),
            damping=np.array(values['admittance.damping']),
            stiffness=np.array(values['admittance.stiffness']),
            force_kp=np.array(values['force.kp']), force_ki=np.array(values['force.ki']),
            force_integral_limit=values['force.integral_limit'],
            position_gain=values['motion.position_gain'],
            orientation_gain=values['motion.orientation_gain'],
            max_linear_speed=values['motion.max_linear_speed'],
            max_angular_speed=values['motion.max_angular_speed'],
            max_compliant_offset=values['admittance.max_offset'],
            ik_damping=values['motion.ik_damping'], wrench_cutoff_hz=values['sensor.cutoff_hz'])
        safety = SafetyLimits(wrench_limit=np.array(values['safety.wrench_limit']),
                              joint_state_timeout=values['safety.joint_state_timeout'],
                              wrench_timeout=values['safety.wrench_timeout'],
                              max_reference_jump=values['safety.max_reference_jump'])
    except ValueError as error:
        raise ConfigError(source, 'gains', str(error)) from error
    return ControllerConfig(
        rate_hz=values['loop.rate_hz'], realtime_priority=values['loop.realtime_priority'],
        cpu=values['loop.cpu'], cpu_dma_latency_us=values['loop.cpu_dma_latency_us'],
        state_divider=values['loop.state_divider'],
        auto_start=values['loop.auto_start'],
        require_wrench=values['loop.require_wrench'], tare_on_start=values['loop.tare_on_start'],
        reference_topic=values['topics.reference'],
        reference_type=values['topics.reference_type'],
        wrench_topic=values['topics.wrench'],
        guidance_topic=(None if values['topics.guidance'] == 'none'
                        else values['topics.guidance']),
        force_setpoint=np.array(values['task.force_setpoint']), gains=gains,
        payload=Payload(mass=values['sensor.payload_mass'],
                        center_of_mass=np.array(values['sensor.payload_com'])),
        safety=safety)


def load_controller_config(path: Path | str | None = None,
                           overrides: dict[str, Any] | None = None) -> ControllerConfig:
    """The configuration without a node: the installed parameter file (or `path`, in the
    same format) with `overrides` by dotted name."""
    return build_config(load_node_settings(PACKAGE, NODE, SETTINGS, overrides, path),
                        str(path or 'hybrid_controller parameters'))
