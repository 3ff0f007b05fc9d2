"""The simulated operator's configuration as validated settings (no rclpy): the parameters of
node `operator`, whose defaults are the installed config/operator.yaml."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from belt_description.config import ConfigError, Setting
from hybrid_controller.operator_model import OperatorSettings

PACKAGE, NODE = 'hybrid_controller', 'simulated_operator'
INTENTIONS = ('correcting', 'seating', 'offset')
# The person's dynamics (operator_model.OperatorSettings), one parameter each.
PERSON: dict[str, Setting] = {
    'stiffness': Setting('float', 0.0, 1e4, 'N/m, how firmly the hand pulls the tool to where '
                         'the person wants it', read_only=True),
    'integral_gain': Setting('float', 0.0, 1e5, 'N/(m s), how the push grows while the tool '
                             'stays off', read_only=True),
    'damping': Setting('float', 0.0, 1e4, 'N s/m of the hand', read_only=True),
    'reaction_delay': Setting('float', 0.0, 2.0, 's, visual-motor delay', read_only=True),
    'force_limit': Setting('float', 0.0, 200.0, 'N, the largest push', read_only=True),
    'noise_std': Setting('float', 0.0, 50.0, 'N, hand tremor (standard deviation)',
                         read_only=True),
    'engage_height': Setting('float', 0.0, 1.0, 'm above the target groove where correcting '
                             'starts (offset intention)', read_only=True),
    'full_height': Setting('float', 0.0, 1.0, 'm above the groove where it is full',
                           read_only=True),
    'integral_limit': Setting('float', 0.0, 1e3, "N, of the integral term's share of the push",
                              read_only=True),
    'ease_from': Setting('float', 0.0, 500.0, 'N of belt tension above which the person eases '
                         'off (correcting intention)', read_only=True),
    'ease_gain': Setting('float', 0.0, 0.01, 'm the person gives way towards the other pulley '
                         'per N of tension above ease_from', read_only=True),
    'lookahead': Setting('float', 0.001, 0.1, 'm along what works the person looks ahead of '
                         'where the reference was (correcting intention)', read_only=True),
}
SETTINGS: dict[str, Setting] = {
    **PERSON,
    'rate_hz': Setting('float', 10.0, 1000.0, 'push updates per second', read_only=True),
    'seed': Setting('int', 0, 2 ** 31 - 1, 'seed of the hand tremor', read_only=True),
    'stale_after': Setting('float', 0.01, 10.0, 's without a correction from the controller '
                           'after which the person lets go'),
    'intention': Setting('str', description="what the person wants: 'correcting' (the path "
                         'corrected onto what works on the real board, easing off as the belt '
                         "pulls), 'seating' (the task's whole seating motion round the real "
                         "pulley, paced by the reference) or 'offset' (the path shifted onto "
                         'the real pulley near it)', read_only=True, choices=INTENTIONS),
    'topics.reference': Setting('str', description='the path (nav_msgs/Path) the controller '
                                'follows: its duration paces the seating intention',
                                read_only=True),
    'enabled': Setting('bool', description='false: the person keeps their hands off (an '
                       'uncorrected run)'),
}


@dataclass(frozen=True)
class OperatorConfig:
    person: OperatorSettings
    rate_hz: float
    seed: int
    stale_after: float
    intention: str
    reference_topic: str
    enabled: bool


def build_config(values: dict[str, Any], source: str = 'operator parameters') -> OperatorConfig:
    try:
        person = OperatorSettings(**{name: float(values[name]) for name in PERSON})
    except ValueError as error:
        raise ConfigError(source, 'person', str(error)) from error
    return OperatorConfig(person=person, rate_hz=values['rate_hz'], seed=values['seed'],
                          stale_after=values['stale_after'], intention=values['intention'],
                          reference_topic=values['topics.reference'],
                          enabled=values['enabled'])
