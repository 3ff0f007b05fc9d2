"""Node `recorder`: records configured topics into rosbag2 MCAP episodes.

`~/start` (std_srvs/Trigger) opens a new episode bag `output_dir/episode_<time>` and
subscribes, as raw CDR (nothing is deserialised), to every configured topic that has a
publisher, with QoS adapted to the publishers as `ros2 bag record` does (reliable only if
every publisher is, transient-local only if every publisher is) and a deep queue; topics
that gain a publisher later are picked up by a rescan every 0.5 s. `~/stop` closes the
bag and reports, per topic, the messages received and written.

Log time is the receive time on the node clock: the middleware's reception stamp on system
time, the node clock when the executor hands the message over with `use_sim_time:=true`
(sim time from /clock); publish time is the sender's source timestamp. Writing happens on a writer thread (`EpisodeWriter`) that
flushes a complete chunk every `flush_period` s, so a crash loses at most that much.

Episode metadata are the parameters `episode.path_id`, `episode.operator`, `episode.seed`,
`episode.outcome`, `episode.notes`: read at start (written at once as the MCAP metadata
record `episode`, so even a crashed episode keeps them) and again at stop (record
`episode_end`); the final values go to metadata.yaml `custom_data` as `episode.<name>`.
"""

from __future__ import annotations

from datetime import datetime
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.validate_full_topic_name import validate_full_topic_name
from std_srvs.srv import Trigger

from belt_description.bags import BagError, qos_profiles_yaml
from belt_description.ros_helpers import message_class, run_node

from demo_recorder.episode_writer import EpisodeWriter

DEFAULT_TOPICS = ['/joint_states', '/force_torque_sensor_broadcaster/wrench',
                  '/hybrid_controller/tool_pose', '/planner/path', '/planner/trajectory',
                  '/hybrid_controller/correction', '/human/wrench', '/clock']
EPISODE_FIELDS = {'path_id': '', 'operator': '', 'seed': -1, 'outcome': '', 'notes': ''}
RESCAN_PERIOD = 0.5  # s between looks for new publishers during an episode


def subscription_qos(publisher_profiles: list, depth: int) -> QoSProfile:
    """QoS that matches every publisher: best effort if any is, latched if all are."""
    reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in publisher_profiles)
    latched = bool(publisher_profiles) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in publisher_profiles)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


def episode_directory(output_dir: Path) -> Path:
    """A new, unused bag directory name: episode_<local time to the millisecond>."""
    stamp = datetime.now().strftime('%Y%m%d_%H%M%S_%f')[:-3]
    candidate, suffix = output_dir / f'episode_{stamp}', 1
    while candidate.exists():
        candidate, suffix = output_dir / f'episode_{stamp}_{suffix}', suffix + 1
    return candidate


class RecorderNode(Node):

    def __init__(self) -> None:
        super().__init__('recorder')
        self.declare_parameter('topics', DEFAULT_TOPICS, ParameterDescriptor(
            description='absolute names of the topics recorded in each episode'))
        self.declare_parameter('output_dir', 'demos', ParameterDescriptor(
            description='directory that receives one bag directory per episode'))
        self.declare_parameter('flush_period', 0.5, ParameterDescriptor(
            description='s between chunk flushes (the most a crash can lose)',
            floating_point_range=[FloatingPointRange(from_value=0.05, to_value=10.0)]))
        self.declare_parameter('queue_depth', 1000, ParameterDescriptor(
            description='subscription queue depth per topic (2 s at 500 Hz)', read_only=True,
            integer_range=[IntegerRange(from_value=1, to_value=100000, step=1)]))
        for name, default in EPISODE_FIELDS.items():
            self.declare_parameter(f'episode.{name}', default, ParameterDescriptor(
                description=f'episode metadata {name!r}, read at start and at stop'
                + ('; -1 = none' if name == 'seed' else '')))
        for topic in self.get_parameter('topics').value:
            try:
                validate_full_topic_name(topic)
            except Exception as error:  # rclpy raises its own name-validation exceptions
                raise ValueError(f'parameter topics: {error}') from None
        self.queue_depth = self.get_parameter('queue_depth').value
        self._episode: EpisodeWriter | None = None
        # Not `_subscriptions`: that is rclpy.Node's own list, the one its executor waits on.
        # Replacing it took the time source's /clock subscription away, so with use_sim_time
        # the node clock stayed at 0 (every log time 0) and no node-clock timer ever fired.
        self._recorded_subscriptions = []
        self._unrecordable: dict[str, str] = {}  # topic -> why it cannot be recorded
        self.create_service(Trigger, '~/start', self._on_start)
        self.create_service(Trigger, '~/stop', self._on_stop)
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(RESCAN_PERIOD, self._subscribe_available)
        self.create_timer(1.0, self._publish_diagnostics)

    def _episode_fields(self) -> dict[str, str]:
        fields = {f'episode.{name}': self.get_parameter(f'episode.{name}').value
                  for name in EPISODE_FIELDS}
        return {key: str(value) for key, value in fields.items()}

    def _on_start(self, request: Trigger.Request, response: Trigger.Response):
        if self._episode is not None:
            response.message = f'an episode is already being recorded into ' \
                               f'{self._episode.bag_path}'
            return response
        output_dir = Path(self.get_parameter('output_dir').value).expanduser()
        fields = self._episode_fields()
        try:
            output_dir.mkdir(parents=True, exist_ok=True)
            bag_path = episode_directory(output_dir)
            episode = EpisodeWriter(bag_path, flush_period=self.get_parameter(
                'flush_period').value, custom_metadata=fields, on_error=self._on_write_error)
            episode.add_metadata('episode', {**fields, 'episode.started': _now_iso()})
        except (OSError, BagError) as error:
            response.message = f'cannot record into {output_dir}: {error}'
            self.get_logger().error(response.message)
            return response
        self._episode = episode
        self._unrecordable = {}
        self._subscribe_available()
        missing = [topic for topic in self.get_parameter('topics').value
                   if not episode.has_topic(topic)]
        response.success = True
        response.message = (f'recording {sorted(episode.received)} into {bag_path}'
                            + (f'; waiting for publishers on {missing}' if missing else ''))
        self.get_logger().info(response.message)
        return response

    def _on_write_error(self, error: str) -> None:
        self.get_logger().error(f'{error}; the episode keeps what was flushed, stop it and '
                                'check the output directory')

    def _subscribe_available(self) -> None:
        """Subscribe to configured topics that have gained a publisher since the last scan."""
        episode = self._episode
        if episode is None:
            return
        advertised = dict(self.get_topic_names_and_types())
        for topic in self.get_parameter('topics').value:
            if episode.has_topic(topic) or topic in self._unrecordable \
                    or not advertised.get(topic):
                continue
            message_type = advertised[topic][0]
            publishers = [info.qos_profile for info in
                          self.get_publishers_info_by_topic(topic)]
            try:
                message_type_class = message_class(message_type)
                episode.add_topic(topic, message_type, qos_profiles_yaml(publishers))
            except (ImportError, AttributeError, BagError) as error:
                self._unrecordable[topic] = str(error)
                self.get_logger().error(f'cannot record {topic} ({message_type}): {error}; '
                                        'recording the other topics')
                continue
            self._recorded_subscriptions.append(self.create_subscription(
                message_type_class, topic,
                lambda data, info, topic=topic: episode.submit(
                    topic, self._receive_time(info), info['source_timestamp'], data),
                subscription_qos(publishers, self.queue_depth), raw=True))
            self.get_logger().info(f'recording {topic} ({message_type})')

    def _receive_time(self, info: dict) -> int:
        """Log time of a message: when it arrived, on the node clock.

        On system time that is the middleware's reception stamp (taken when DDS received
        the sample, so executor latency does not blur the recorded timing); on sim time it
        is the node clock when the executor hands the message over, as rosbag2 records.
        """
        clock = self.get_clock()
        if not clock.ros_time_is_active and info.get('received_timestamp'):
            return info['received_timestamp']
        return clock.now().nanoseconds

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response):
        if self._episode is None:
            response.message = 'no episode is being recorded'
            return response
        summary = self._close()
        response.success = summary.error is None
        response.message = summary.describe()
        if summary.error:
            self.get_logger().error(response.message)
        else:
            self.get_logger().info(response.message)
        return response

    def _close(self):
        for subscription in self._recorded_subscriptions:
            self.destroy_subscription(subscription)
        self._recorded_subscriptions = []
        episode, self._episode = self._episode, None
        fields = self._episode_fields()
        episode.add_metadata('episode_end', {**fields, 'episode.stopped': _now_iso()})
        episode.set_custom_data(fields)
        return episode.close()

    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus(name='recorder', hardware_id='demo_recorder')
        episode = self._episode
        if episode is None:
            status.level, status.message = DiagnosticStatus.OK, 'idle'
        else:
            written = episode.written
            status.level = DiagnosticStatus.ERROR if episode.error else DiagnosticStatus.OK
            status.message = episode.error or f'recording into {episode.bag_path}'
            status.values = [KeyValue(key=f'{topic} received/written',
                                      value=f'{count}/{written.get(topic, 0)}')
                             for topic, count in episode.received.items()]
        message = DiagnosticArray(status=[status])
        message.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics_publisher.publish(message)

    def destroy_node(self) -> None:
        if self._episode is not None:
            self._close()  # a clean shutdown never leaves a bag without its metadata
        super().destroy_node()


def _now_iso() -> str:
    return datetime.now().astimezone().isoformat(timespec='milliseconds')


def main(args: list[str] | None = None) -> int:
    return run_node(RecorderNode, args)


if __name__ == '__main__':
    raise SystemExit(main())
