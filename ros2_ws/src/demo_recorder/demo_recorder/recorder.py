"""Node `recorder`: records configured topics into rosbag2 MCAP episodes, every message.

`~/start` (std_srvs/Trigger) opens a new episode bag `output_dir/episode_<time>`, subscribes,
as raw CDR (nothing is deserialised), to every configured topic that has a publisher, with
QoS adapted to the publishers as `ros2 bag record` does (reliable only if every publisher
is, transient-local only if every publisher is) and a deep queue, and answers once every
subscription has matched its publishers (at most `match_timeout` s); topics that gain a
publisher later are picked up by a rescan every 0.5 s. The messages are taken out of DDS by
an intake thread of the recorder's own (`intake.py`: the executor was too slow), written by
a writer thread (`EpisodeWriter`) that flushes a complete chunk every `flush_period` s, so a
crash loses at most that much. `~/stop` takes what had arrived by then, closes the bag and
answers a JSON object (`episode_check.episode_report`): per topic the messages expected
(the publisher's count, from DDS sequence numbers), received, written and lost, and whether
the episode is `complete`.

Log time: with `use_sim_time:=true` the sim time of the newest /clock received before the
message (the sim time at reception), else the middleware's reception stamp (system time);
publish time is the sender's source timestamp. With sim time the recorder also publishes
its progress on `~/progress` (rosgraph_msgs/Clock: the newest /clock taken), which a sim in
fast mode waits for, so a recorder that falls behind slows the lockstep instead of losing
messages (docs/SIM_BRIDGE.md); at the stop it releases the sim. On sim time the node's clock
is the newest /clock the intake took: the recorder hears /clock only while it records, and
not through rclpy's time source too, which would wake its executor 500 times a sim second.

Episode metadata are the parameters `episode.path_id`, `episode.operator`, `episode.seed`,
`episode.outcome`, `episode.notes`: read at start (written at once as the MCAP metadata
record `episode`, so even a crashed episode keeps them) and again at stop (record
`episode_end`); the final values go to metadata.yaml `custom_data` as `episode.<name>`.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Mapping
from datetime import datetime
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock as RosClock
from rclpy.clock_type import ClockType
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.validate_full_topic_name import validate_full_topic_name
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from belt_common.answering_node import AnsweringNode
from belt_common.bags import BagError, qos_profiles_yaml
from belt_common.messages import message_class
from belt_common.node_main import run_node
from belt_common.parameter_schema import Params
from belt_common.parameters import NodeParameters
from belt_common.qos import COMMAND_QOS
from belt_description.config import ConfigError
from demo_recorder.episode_check import describe_report, episode_report
from demo_recorder.episode_writer import EpisodeWriter
from demo_recorder.intake import CLOCK_TOPIC, Intake

# TEST HOOK, not a parameter: seconds the writer thread sleeps before writing each flush
# period's messages (a slow disk), read once when the node starts; tests load the recorder
# with it (tests/test_recorder_lockstep.py). Unset or 0: no stall.
WRITER_STALL_VARIABLE = 'BELT_TEST_RECORDER_WRITER_STALL'


def writer_stall(environment: Mapping[str, str]) -> float:
    """The test hook's stall (s) from `environment`; a bad value is a ConfigError."""
    text = environment.get(WRITER_STALL_VARIABLE, '0')
    try:
        stall = float(text)
    except ValueError:
        stall = math.nan
    if not 0.0 <= stall <= 60.0:
        raise ConfigError('environment', WRITER_STALL_VARIABLE,
                          f'must be a number of seconds from 0 to 60, got {text!r}')
    return stall


def checked(params: Params) -> Params:
    """`params` if every recorded topic is a valid absolute name, else a ConfigError."""
    for topic in params.topics:
        try:
            validate_full_topic_name(topic)
        except Exception as error:  # rclpy raises its own name-validation exceptions
            raise ConfigError('recorder parameters', 'topics', str(error)) from None
    return params


def episode_metadata(params: Params) -> dict[str, str]:
    """The episode's metadata by `episode.<name>`, as the bag stores it (text)."""
    return {f'episode.{name}': str(value) for name, value in params.episode.flat().items()}


RESCAN_PERIOD = 0.5  # s between looks for new publishers during an episode
DRAIN_TIMEOUT = 10.0  # s a stop may take to take what had arrived (a queue_depth at most)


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


class RecorderNode(AnsweringNode):

    def __init__(self) -> None:
        super().__init__('recorder')
        self.parameters = NodeParameters(self, 'demo_recorder', 'recorder', checked)
        self.writer_stall = writer_stall(os.environ)
        self.queue_depth = self.parameters.config.queue_depth
        self.sim_time = bool(self.get_parameter('use_sim_time').value)
        if self.sim_time:
            self.forgo_clock_topic()  # the intake sets the clock (the module's docstring)
        self._episode: EpisodeWriter | None = None
        self._intake: Intake | None = None
        self._unrecordable: dict[str, str] = {}  # topic -> why it cannot be recorded
        self._lost_reported = 0
        self.create_service(Trigger, '~/start', self._on_start)
        self.create_service(Trigger, '~/stop', self._on_stop)
        self.diagnostics_publisher = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.progress_publisher = self.create_publisher(Clock, '~/progress', COMMAND_QOS)
        # On the steady clock: publishers are looked for and losses reported even while a
        # simulation (the node clock with use_sim_time) is paused.
        steady = RosClock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(RESCAN_PERIOD, self._subscribe_available, clock=steady)
        self.create_timer(1.0, self._publish_diagnostics, clock=steady)

    def _on_start(self, request: Trigger.Request, response: Trigger.Response):
        if self._episode is not None:
            response.message = f'an episode is already being recorded into ' \
                               f'{self._episode.bag_path}'
            return response
        config = self.parameters.config
        output_dir = Path(config.output_dir).expanduser()
        fields = episode_metadata(config)
        try:
            output_dir.mkdir(parents=True, exist_ok=True)
            bag_path = episode_directory(output_dir)
            episode = EpisodeWriter(bag_path, flush_period=config.flush_period,
                                    custom_metadata=fields, on_error=self._on_write_error,
                                    test_stall=self.writer_stall)
            episode.add_metadata('episode', {**fields, 'episode.started': _now_iso()})
        except (OSError, BagError) as error:
            response.message = f'cannot record into {output_dir}: {error}'
            self.get_logger().error(response.message)
            return response
        self._episode = episode
        self._intake = Intake(self, episode, sim_start_ns=self.get_clock().now().nanoseconds
                              if self.sim_time else None,
                              max_queued=config.max_queued,
                              progress_publisher=self.progress_publisher)
        self._unrecordable = {}
        self._lost_reported = 0
        deadline = time.monotonic() + config.match_timeout
        if self.sim_time:
            # /clock first, and its first message taken before anything else is subscribed:
            # every recorded message then arrives after a /clock that tells its sim time.
            self._subscribe_available(only=CLOCK_TOPIC)
            while self._intake.sim_clock.newest_ns is None and time.monotonic() < deadline:
                time.sleep(0.005)
            if self._intake.sim_clock.newest_ns is not None:
                # What arrives stamped before it (latched messages) gets its time: the node
                # clock, set only while recording, may still be at the last episode's end.
                self._intake.sim_clock.start_ns = self._intake.sim_clock.newest_ns
        self._subscribe_available()
        while self._intake.unmatched() and time.monotonic() < deadline:
            time.sleep(0.01)  # the episode begins once DDS delivers every publisher's data
        unmatched = self._intake.unmatched()
        missing = [topic for topic in config.topics if not episode.has_topic(topic)]
        response.success = True
        response.message = (f'recording {sorted(episode.received)} into {bag_path}'
                            + (f'; waiting for publishers on {missing}' if missing else '')
                            + (f'; not yet matched: {unmatched}' if unmatched else '')
                            + ('; no /clock yet: messages before the first get the last '
                               'sim time this recorder took (0 if none)'
                               if self.sim_time and self._intake.sim_clock.newest_ns is None
                               else ''))
        self.get_logger().info(response.message)
        return response

    def _on_write_error(self, error: str) -> None:
        self.get_logger().error(f'{error}; the episode keeps what was flushed, stop it and '
                                'check the output directory')

    def _subscribe_available(self, only: str | None = None) -> None:
        """Subscribe to configured topics that have gained a publisher since the last scan
        (and, with sim time, to /clock for the time even if it is not recorded)."""
        episode, intake = self._episode, self._intake
        if episode is None:
            return
        advertised = dict(self.get_topic_names_and_types())
        topics = list(self.parameters.config.topics)
        stamping_only = intake.sim_clock is not None and CLOCK_TOPIC not in topics
        for topic in topics + ([CLOCK_TOPIC] if stamping_only else []):
            if only is not None and topic != only:
                continue
            if intake.has_topic(topic):
                intake.saw_publishers(topic, self.count_publishers(topic))
                continue
            if topic in self._unrecordable or not advertised.get(topic):
                continue
            record = not (stamping_only and topic == CLOCK_TOPIC)
            message_type = advertised[topic][0]
            publishers = [info.qos_profile for info in
                          self.get_publishers_info_by_topic(topic)]
            try:
                message_type_class = message_class(message_type)
                if record:
                    episode.add_topic(topic, message_type, qos_profiles_yaml(publishers))
            except (ImportError, AttributeError, BagError) as error:
                self._unrecordable[topic] = str(error)
                self.get_logger().error(f'cannot record {topic} ({message_type}): {error}; '
                                        'recording the other topics')
                continue
            intake.add(topic, message_type_class, subscription_qos(publishers, self.queue_depth),
                       len(publishers), record=record)
            self.get_logger().info(f'recording {topic} ({message_type})' if record else
                                   f'taking {topic} for the sim time (not recorded)')

    def _on_stop(self, request: Trigger.Request, response: Trigger.Response):
        if self._episode is None:
            response.message = 'no episode is being recorded'
            return response
        report = self._close()
        response.success = report['error'] is None
        response.message = json.dumps(report)
        # (Two calls: rclpy refuses one call site logging at two severities.)
        if report['complete']:
            self.get_logger().info(describe_report(report))
        else:
            self.get_logger().error(describe_report(report))
        return response

    def _close(self) -> dict:
        intake, self._intake = self._intake, None
        drained = intake.finish(DRAIN_TIMEOUT)
        episode, self._episode = self._episode, None
        fields = episode_metadata(self.parameters.config)
        episode.add_metadata('episode_end', {**fields, 'episode.stopped': _now_iso()})
        episode.set_custom_data(fields)
        summary = episode.close()
        information = summary.metadata
        start_ns = information['starting_time']['nanoseconds_since_epoch']
        return episode_report(
            bag=str(summary.bag), accounts=intake.accounts, written=summary.written,
            error=summary.error, write_seconds=summary.write_seconds,
            log_clock='sim' if intake.sim_clock is not None else 'system',
            start_ns=start_ns if information['message_count'] else None,
            end_ns=start_ns + information['duration']['nanoseconds']
            if information['message_count'] else None,
            drained=drained, waiting_for=[t for t in self.parameters.config.topics
                                          if t not in intake.accounts])

    def _publish_diagnostics(self) -> None:
        status = DiagnosticStatus(name='recorder', hardware_id='demo_recorder')
        episode, intake = self._episode, self._intake
        if episode is None or intake is None:
            status.level, status.message = DiagnosticStatus.OK, 'idle'
        else:
            written = episode.written
            accounts = dict(intake.accounts)
            lost = {topic: account.lost for topic, account in accounts.items()
                    if account.lost}
            status.level = (DiagnosticStatus.ERROR if episode.error else
                            DiagnosticStatus.WARN if lost else DiagnosticStatus.OK)
            status.message = episode.error or (
                f'LOST {sum(lost.values())} messages {lost} recording into {episode.bag_path}'
                if lost else f'recording into {episode.bag_path}')
            status.values = [KeyValue(key=f'{topic} expected/received/written/lost',
                                      value=f'{account.expected}/{account.received}/'
                                            f'{written.get(topic, 0)}/{account.lost}')
                             for topic, account in accounts.items()]
            status.values.append(KeyValue(key='queued for the writer',
                                          value=str(episode.queued)))
            status.values.append(KeyValue(key='intake paused for the writer (s)',
                                          value=f'{intake.paused_s:.2f}'))
            if sum(lost.values()) > self._lost_reported:
                self._lost_reported = sum(lost.values())
                self.get_logger().warn(f'messages lost on their way to the recorder: {lost} '
                                       '(the recorder or its machine is too slow)')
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
