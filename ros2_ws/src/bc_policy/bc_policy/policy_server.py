"""Node `policy_server`: serves a trained behaviour-cloning policy as reference paths.

`~/generate` (nav_msgs/srv/GetPlan) rolls the policy out from the request's start pose.
Until a policy file is given (`policy_path`), the node answers every request with an empty
path and reports "no policy loaded" on /diagnostics, so a graph can be brought up before
training.
"""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from nav_msgs.srv import GetPlan
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node

from belt_description.ros_helpers import run_node


class PolicyServerNode(Node):

    def __init__(self) -> None:
        super().__init__('policy_server')
        self.declare_parameter('policy_path', '', ParameterDescriptor(
            description='trained policy file; empty: serve no policy', read_only=True))
        policy_path = self.get_parameter('policy_path').value
        if policy_path:
            # Policy files and their rollout are defined by behaviour cloning (issue 7);
            # refusing a path now beats pretending to serve it.
            raise ValueError(f'policy_path {policy_path!r}: loading trained policies is not '
                             'implemented yet; start without policy_path')
        self._status = 'no policy loaded'
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_service(GetPlan, '~/generate', self._on_generate)
        self.create_timer(1.0, self._publish_diagnostics)

    def _on_generate(self, request: GetPlan.Request, response: GetPlan.Response):
        self.get_logger().error(f'cannot generate a path: {self._status}')
        return response

    def _publish_diagnostics(self) -> None:
        message = DiagnosticArray(status=[DiagnosticStatus(
            level=DiagnosticStatus.WARN, name='policy_server', message=self._status)])
        message.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_publisher.publish(message)


def main(args: list[str] | None = None) -> int:
    return run_node(PolicyServerNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
