"""Node `operator`: the simulated person who corrects the path by pushing the tool.

It reads the simulator's truth (`/sim/truth`, for the target pulley's real offset), the
measured tool pose, the controller's live correction (so it sees the reference as tool
minus correction) and the path the controller follows (`topics.reference`, nav_msgs/Path,
for its duration: the person keeps pace with it), and publishes the push on `/human/wrench`
(WrenchStamped, base frame), which the simulator applies to the tool; what the person
intends is published on `~/intended_correction` (Vector3Stamped) for evaluation. What they
want (`intention`: `correcting`, the path corrected onto what works on the real board,
easing off when the belt's tension, read from `/sim/belt_state`, nears its limit;
`seating`, the task's whole seating motion round the real pulley; or `offset`, the path
shifted onto the real pulley near it) and the person's dynamics are in
`operator_model.py`. It runs on the ROS clock, so in the
simulator's fast mode (`use_sim_time`) it keeps sim time like everything else. It only
pushes while the controller is following (a correction arrived within `stale_after`)
and the parameter `enabled` is true.
"""

from __future__ import annotations

import json

import numpy as np
from geometry_msgs.msg import PoseStamped, Vector3Stamped, WrenchStamped
from nav_msgs.msg import Path
from rclpy.node import Node
from std_msgs.msg import String

from belt_common.messages import time_to_nanoseconds
from belt_common.node_main import run_node
from belt_common.parameters import NodeParameters
from belt_common.qos import LATCHED_QOS, STATE_PUBLISHER_QOS, STATE_SUBSCRIBER_QOS
from belt_description.task_board import load_task_board
from hybrid_controller.operator_config import NODE, PACKAGE, SETTINGS, build_config
from hybrid_controller.operator_model import (
    CorrectingIntention,
    OffsetIntention,
    SeatingIntention,
    SimulatedOperator,
)

TRUTH_TOPIC = '/sim/truth'
BELT_STATE_TOPIC = '/sim/belt_state'


class OperatorNode(Node):

    def __init__(self) -> None:
        super().__init__(NODE)
        self.parameters = NodeParameters(self, PACKAGE, NODE, SETTINGS, build_config)
        config = self.parameters.config
        self.intention_kind = config.intention
        self.board = load_task_board()
        self._reference_duration: float | None = None
        self._following_since: float | None = None
        self.base_p_groove = self.board.base_T_pulley(self.board.target)[:3, 3]
        self._settings = config.person
        self.operator: SimulatedOperator | None = None
        self._tool: np.ndarray | None = None
        self._correction: np.ndarray | None = None
        self._correction_time = -np.inf
        self.wrench_publisher = self.create_publisher(WrenchStamped, '/human/wrench',
                                                      STATE_PUBLISHER_QOS)
        self.intended_publisher = self.create_publisher(Vector3Stamped, '~/intended_correction',
                                                        STATE_PUBLISHER_QOS)
        self.create_subscription(String, TRUTH_TOPIC, self._on_truth, LATCHED_QOS)
        self.create_subscription(PoseStamped, '/hybrid_controller/tool_pose', self._on_tool,
                                 STATE_SUBSCRIBER_QOS)
        self.create_subscription(Vector3Stamped, '/hybrid_controller/correction',
                                 self._on_correction, STATE_SUBSCRIBER_QOS)
        self.create_subscription(Path, config.reference_topic, self._on_reference, LATCHED_QOS)
        # The belt's pull the person's hand feels: its tension (z of the sim's belt state).
        self._tension = 0.0
        self.create_subscription(Vector3Stamped, BELT_STATE_TOPIC, self._on_belt_state,
                                 STATE_SUBSCRIBER_QOS)
        self.create_timer(1.0 / config.rate_hz, self._update)
        self.get_logger().info('waiting for the simulator truth on ' + TRUTH_TOPIC)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_truth(self, message: String) -> None:
        try:
            truth = json.loads(message.data)
            offset = np.array(truth['target_offset_m'], dtype=float)
            if offset.shape != (2,) or not np.all(np.isfinite(offset)):
                raise ValueError(f'target_offset_m must be two numbers, got {offset}')
        except (ValueError, KeyError, TypeError) as error:
            self.get_logger().error(f'ignoring unusable truth: {error}')
            return
        base_offset = self.board.base_T_board[:3, :3] @ np.append(offset, 0.0)
        true_board = self.board.with_target_offset(offset)
        if self.intention_kind == 'correcting':
            intention = CorrectingIntention(self._settings, true_board.base_seating_path(),
                                            true_board.base_T_pulley(true_board.looped_on)[:3, 3],
                                            true_board.base_T_board[:3, 2])
        elif self.intention_kind == 'seating':
            intention = SeatingIntention(true_board.base_seating_path())
        else:
            intention = OffsetIntention(self._settings, self.base_p_groove, base_offset)
        self.operator = SimulatedOperator(self._settings, intention,
                                          self.parameters.config.seed)
        self.get_logger().info(f'truth: the target pulley is off by '
                               f'{np.round(offset * 1000, 2).tolist()} mm; correcting for it')

    def _on_reference(self, message: Path) -> None:
        if len(message.poses) < 2:
            self._reference_duration = None
            return
        stamps = [time_to_nanoseconds(pose.header.stamp) for pose in message.poses]
        self._reference_duration = max((stamps[-1] - stamps[0]) * 1e-9, 1e-3)

    def _on_belt_state(self, message: Vector3Stamped) -> None:
        if np.isfinite(message.vector.z):
            self._tension = float(message.vector.z)

    def _on_tool(self, message: PoseStamped) -> None:
        p = message.pose.position
        self._tool = np.array([p.x, p.y, p.z])

    def _on_correction(self, message: Vector3Stamped) -> None:
        v = message.vector
        self._correction = np.array([v.x, v.y, v.z])
        self._correction_time = self._now()

    def _update(self) -> None:
        now = self._now()
        config = self.parameters.config
        following = now - self._correction_time <= config.stale_after
        enabled = config.enabled
        if self.operator is None or self._tool is None or not following or not enabled:
            if self.operator is not None:
                self.operator.reset()  # not guiding: hands off
            self._following_since = None
            return
        if self._following_since is None:
            self._following_since = now  # the robot has just started along the reference
        progress = ((now - self._following_since) / self._reference_duration
                    if self._reference_duration else 0.0)
        reference = self._tool - self._correction
        push, intended = self.operator.force(now, self._tool, reference, progress,
                                             self._tension)
        stamp = self.get_clock().now().to_msg()
        wrench = WrenchStamped()
        wrench.header.stamp, wrench.header.frame_id = stamp, 'base_link'
        wrench.wrench.force.x, wrench.wrench.force.y, wrench.wrench.force.z = map(float, push)
        self.wrench_publisher.publish(wrench)
        vector = Vector3Stamped()
        vector.header = wrench.header
        vector.vector.x, vector.vector.y, vector.vector.z = map(float, intended)
        self.intended_publisher.publish(vector)


def main(args: list[str] | None = None) -> int:
    return run_node(OperatorNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
