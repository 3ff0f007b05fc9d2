"""Node `recorder`: records configured topics into rosbag2 MCAP episodes.

`~/start` (std_srvs/Trigger) opens a new episode bag under `output_dir`, subscribing to
every configured topic that has a publisher, as raw CDR so no message is deserialised;
`~/stop` closes it and reports how many messages each topic wrote. Bags are written by
rosbags' rosbag2 Writer (metadata.yaml version 9, MCAP storage), so `ros2 bag` and any
MCAP reader open them.
"""

from __future__ import annotations

import time
from pathlib import Path

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore
from std_srvs.srv import Trigger

from belt_description.ros_helpers import message_class, run_node

DEFAULT_TOPICS = ['/joint_states', '/forward_position_controller/commands',
                  '/hybrid_controller/tool_pose', '/planner/trajectory', '/planner/path']


def subscription_qos(publisher_profiles: list) -> QoSProfile:
    """QoS that matches every publisher: best effort if any is, latched if all are."""
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in publisher_profiles)
    latched = bool(publisher_profiles) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publisher_profiles)
    return QoSProfile(depth=1000,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


class RecorderNode(Node):

    def __init__(self) -> None:
        super().__init__('recorder')
        self.declare_parameter('topics', DEFAULT_TOPICS, ParameterDescriptor(
            description='topics to record in each episode'))
        self.declare_parameter('output_dir', 'demos', ParameterDescriptor(
            description='directory that receives one bag directory per episode'))
        self.typestore: Typestore = get_typestore(Stores.ROS2_JAZZY)
        self._writer: Writer | None = None
        self._bag_path: Path | None = None
        self._subscriptions = []
        self._counts: dict[str, int] = {}
        self.create_service(Trigger, '~/start', self._on_start)
        self.create_service(Trigger, '~/stop', self._on_stop)
        # Publishers may appear after an episode starts (nodes coming up): rescan for them.
        self.create_timer(0.5, self._subscribe_available)

    def _on_start(self, request: Trigger.Request, response: Trigger.Response):
        if self._writer is not None:
            response.message = 'an episode is already being recorded'
            return response
        output_dir = Path(self.get_parameter('output_dir').value).expanduser()
        bag_path = output_dir / time.strftime('episode_%Y%m%d_%H%M%S')
        try:
            output_dir.mkdir(parents=True, exist_ok=True)
            writer = Writer(bag_path, version=9, storage_plugin=StoragePlugin.MCAP)
            writer.open()
        except (OSError, WriterError) as error:
            response.message = f'cannot open a bag in {output_dir}: {error}'
            self.get_logger().error(response.message)
            return response
        self._writer, self._bag_path = writer, bag_path
        self._subscribe_available()
        missing = [topic for topic in self.get_parameter('topics').value
                   if topic not in self._counts]
        response.success = True
        response.message = (f'recording {sorted(self._counts)} into {bag_path}'
                            + (f'; waiting for publishers on {missing}' if missing else ''))
        self.get_logger().info(response.message)
        return response

    def _subscribe_available(self) -> None:
        """Subscribe to configured topics that have gained a publisher since the last scan."""
        if self._writer is None:
            return
        advertised = dict(self.get_topic_names_and_types())
        for topic in self.get_parameter('topics').value:
            if topic in self._counts or not advertised.get(topic):
                continue
            message_type = advertised[topic][0]
            connection = self._writer.add_connection(topic, message_type,
                                                     typestore=self.typestore)
            qos = subscription_qos([info.qos_profile for info in
                                    self.get_publishers_info_by_topic(topic)])
            self._subscriptions.append(self.create_subscription(
                message_class(message_type), topic,
                lambda data, connection=connection: self._write(connection, data),
                qos, raw=True))
            self._counts[topic] = 0
            self.get_logger().info(f'recording {topic} ({message_type})')

    def _write(self, connection, data: bytes) -> None:
        if self._writer is None:
            return
        self._writer.write(connection, self.get_clock().now().nanoseconds, data)
        self._counts[connection.topic] += 1

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response):
        if self._writer is None:
            response.message = 'no episode is being recorded'
            return response
        counts = dict(self._counts)
        self._close()
        response.success = True
        response.message = (f'episode {self._bag_path} closed; messages written per topic: '
                            f'{counts}')
        self.get_logger().info(response.message)
        return response

    def _close(self) -> None:
        for subscription in self._subscriptions:
            self.destroy_subscription(subscription)
        self._subscriptions = []
        self._counts = {}
        writer, self._writer = self._writer, None
        if writer is not None:
            writer.close()

    def destroy_node(self) -> None:
        self._close()  # a clean shutdown never leaves a bag without its metadata
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(RecorderNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
