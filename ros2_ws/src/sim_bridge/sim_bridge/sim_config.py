"""The simulator node's configuration as validated settings (no rclpy): the parameters of node
`sim`, whose defaults are the installed config/sim.yaml."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from belt_description.config import ConfigError, Setting
from sim_bridge.truth import Randomisation
from sim_bridge.world import SensorNoise

PACKAGE, NODE = 'sim_bridge', 'sim'
TIME_MODES = ('real_time', 'fast')
AT_RESET = 'applied at the next ~/reset with seed >= 0'
SETTINGS: dict[str, Setting] = {
    'rate_hz': Setting('float', 100.0, 2000.0, 'physics and state rate (Hz); the UR10e RTDE '
                       'rate is 500', read_only=True),
    'gui': Setting('bool', description='open the PyBullet GUI (needs a display)',
                   read_only=True),
    'time_mode': Setting('str', description="'real_time' (paced to the wall clock) or 'fast' "
                         '(as fast as possible, in lockstep with the controller)',
                         read_only=True, choices=TIME_MODES),
    'with_belt': Setting('bool', description='simulate the belt (false: the arm and board '
                         'only)', read_only=True),
    'seed': Setting('int', -1, 2 ** 31 - 1, 'truth seed used by ~/reset; -1: the nominal world'),
    'target_offset_radius': Setting('float', 0.0, 0.01, 'target pulley offset, radius of the '
                                    f'disc (m); {AT_RESET}'),
    'target_offset_bias_x': Setting('float', -0.01, 0.01, 'systematic target pulley offset '
                                    'along board x (m), added to the random disc; ' + AT_RESET),
    'target_offset_bias_y': Setting('float', -0.01, 0.01, 'the same along board y (m); '
                                    + AT_RESET),
    'rest_length_spread': Setting('float', 0.0, 0.05, 'belt rest length spread, relative +-; '
                                  + AT_RESET),
    'stiffness_spread': Setting('float', 0.0, 0.5, 'belt stiffness spread, relative +-; '
                                + AT_RESET),
    'damping_spread': Setting('float', 0.0, 0.9, 'belt damping spread, relative +-; '
                              + AT_RESET),
    'friction_spread': Setting('float', 0.0, 0.5, 'belt friction spread, absolute +-; '
                               + AT_RESET),
    'tension_limit': Setting('float', 1.0, 500.0, 'belt tension the episode must stay below to '
                             'succeed (N)'),
    'human_wrench_timeout': Setting('float', 0.002, 10.0, 'stop applying /human/wrench this '
                                    'long (sim s) after the last one'),
    'lockstep_timeout': Setting('float', 0.0001, 10.0, 'fast mode: wall seconds to wait for a '
                                'command (and a person\'s push, once pushes come) after each '
                                'state'),
    'human_delay': Setting('float', 0.0, 1.0, 'sim s from a /human/wrench stamp to the step it '
                           'is applied at (fast mode: the sim waits for the push that is due)'),
    'schedule.release_at': Setting('float', -1.0, 1e9, 'sim s at which the gripper lets go of '
                                   'the belt (a time at or before the last ~/reset: none)'),
    'schedule.hold_at': Setting('float', -1.0, 1e9, 'sim s at which the sim stops stepping '
                                'until the next ~/reset, so ~/evaluate sees that instant (a '
                                'time at or before the last ~/reset: none)'),
    'hold_until_reset': Setting('bool', description='take no step before the first ~/reset '
                                '(holding at sim time 0, said on /sim/held): a client that '
                                'resets before every episode gets no steps that nobody uses',
                                read_only=True),
    'recorder_progress_topic': Setting('str', description="fast mode: a recorder's progress "
                                       '(rosgraph_msgs/Clock, the newest sim time it has '
                                       "taken) to wait for; '' waits for none",
                                       read_only=True, may_be_empty=True),
    'recorder_window': Setting('float', 0.01, 10.0, 'fast mode: sim seconds a recorder may lag '
                               'before the sim waits for it (then until it is within half of '
                               'that)', read_only=True),
    'recorder_timeout': Setting('float', 0.1, 60.0, 'fast mode: wall seconds without a progress '
                                'report after which a recorder is no longer waited for (it '
                                'died)', read_only=True),
    'force_noise': Setting('float', 0.0, 50.0, 'wrist sensor force noise, standard deviation '
                           '(N)', read_only=True),
    'torque_noise': Setting('float', 0.0, 5.0, 'wrist sensor torque noise, standard deviation '
                            '(N m)', read_only=True),
    'marker_rate_hz': Setting('float', 0.1, 500.0, 'rate of /sim/belt_markers (sim Hz)'),
}
RANDOMISATION = ('target_offset_radius', 'target_offset_bias_x', 'target_offset_bias_y',
                 'rest_length_spread', 'stiffness_spread', 'damping_spread', 'friction_spread')


@dataclass(frozen=True)
class SimConfig:
    rate_hz: float
    gui: bool
    time_mode: str
    with_belt: bool
    seed: int
    randomisation: Randomisation
    tension_limit: float
    human_wrench_timeout: float
    lockstep_timeout: float
    human_delay: float
    release_at: float
    hold_at: float
    hold_until_reset: bool
    recorder_progress_topic: str
    recorder_window: float
    recorder_timeout: float
    noise: SensorNoise
    marker_rate_hz: float


def build_config(values: dict[str, Any], source: str = 'sim parameters') -> SimConfig:
    try:
        randomisation = Randomisation(**{name: values[name] for name in RANDOMISATION})
    except ValueError as error:  # spreads that are each in range but together are not
        raise ConfigError(source, 'randomisation', str(error)) from error
    return SimConfig(
        rate_hz=values['rate_hz'], gui=values['gui'], time_mode=values['time_mode'],
        with_belt=values['with_belt'], seed=values['seed'], randomisation=randomisation,
        tension_limit=values['tension_limit'],
        human_wrench_timeout=values['human_wrench_timeout'],
        lockstep_timeout=values['lockstep_timeout'], human_delay=values['human_delay'],
        release_at=values['schedule.release_at'], hold_at=values['schedule.hold_at'],
        hold_until_reset=values['hold_until_reset'],
        recorder_progress_topic=values['recorder_progress_topic'],
        recorder_window=values['recorder_window'], recorder_timeout=values['recorder_timeout'],
        noise=SensorNoise(values['force_noise'], values['torque_noise']),
        marker_rate_hz=values['marker_rate_hz'])
