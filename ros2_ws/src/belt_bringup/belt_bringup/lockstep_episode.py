"""One recorded episode of the sim in fast mode, in lockstep with the controller, and what
its bag holds: the recorder's check in the running graph (bench/recorder.py measures it,
tests/test_recorder_lockstep.py asserts it).

The sim (fast mode, as fast as the lockstep goes), the hybrid controller (use_sim_time,
holding the arm: it answers every state) and the recorder (use_sim_time, the experiment's
topics) run as their own processes; this process resets the sim, starts the recorder, lets
`seconds` of sim time pass and stops it. Optionally `load` busy processes compete for the
CPU meanwhile. `bag_steps` then reads the bag back with rosbags (not the recorder's code)
and checks every sim-stamped topic step by step.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import rclpy
from geometry_msgs.msg import PoseStamped
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from std_srvs.srv import Trigger

from belt_common.process_graph import NodeProcess
from belt_common.qos import STATE_SUBSCRIBER_QOS

STEP_NS = 2_000_000  # the sim's 500 Hz step
# The experiment's recorded topics (belt_bringup/config/cell.yaml, recorder.topics).
EXPERIMENT_TOPICS = ['/joint_states', '/force_torque_sensor_broadcaster/wrench',
                     '/hybrid_controller/tool_pose', '/hybrid_controller/correction',
                     '/experiment/reference', '/human/wrench',
                     '/simulated_operator/intended_correction',
                     '/sim/belt_state', '/clock']
# Published by the sim once per step, stamped with the step's sim time.
SIM_STEP_TOPICS = ('/clock', '/joint_states', '/force_torque_sensor_broadcaster/wrench',
                   '/sim/belt_state')
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


@dataclass
class Episode:
    bag: Path
    report: dict          # the recorder's stop answer
    sim_metrics: dict     # the sim's ~/evaluate (recorder_waits, lockstep_misses, ...)
    sim_seconds: float
    wall_seconds: float
    recorder_cpu_s: float
    load_before: float
    load_after: float
    logs: dict[str, Path] = field(default_factory=dict)

    @property
    def real_time_factor(self) -> float:
        return self.sim_seconds / self.wall_seconds


class _Client:
    def __init__(self) -> None:
        self.node = rclpy.create_node('lockstep_episode')
        self.sim_ns: int | None = None
        self.tool_poses = 0  # the controller publishes one per cycle: it hears the sim
        self.node.create_subscription(Clock, '/clock', self._on_clock, STATE_SUBSCRIBER_QOS)
        self.node.create_subscription(PoseStamped, '/hybrid_controller/tool_pose',
                                      self._on_tool_pose, STATE_SUBSCRIBER_QOS)

    def _on_tool_pose(self, message: PoseStamped) -> None:
        self.tool_poses += 1

    def _on_clock(self, message: Clock) -> None:
        self.sim_ns = message.clock.sec * 1_000_000_000 + message.clock.nanosec

    def trigger(self, name: str, timeout: float = 60.0, require: bool = True) -> str:
        client = self.node.create_client(Trigger, name)
        if not client.wait_for_service(timeout_sec=timeout):
            raise RuntimeError(f'{name} did not come up')
        future = client.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(self.node, future, timeout_sec=timeout)
        if not future.done():
            raise RuntimeError(f'{name} did not answer')
        self.node.destroy_client(client)
        if require and not future.result().success:
            raise RuntimeError(f'{name}: {future.result().message}')
        return future.result().message

    def wait(self, done, timeout: float, what: str) -> None:
        deadline = time.monotonic() + timeout
        while not done():
            if time.monotonic() > deadline:
                raise RuntimeError(f'{what}: not within {timeout} s')
            rclpy.spin_once(self.node, timeout_sec=0.02)

    def wait_sim(self, sim_ns: int, timeout: float) -> None:
        self.wait(lambda: self.sim_ns is not None and self.sim_ns >= sim_ns, timeout,
                  f'sim time {sim_ns * 1e-9:.3f} s (at {self.sim_ns})')


def record_episode(out: Path, seconds: float, *, recorder: dict | None = None,
                   sim: dict | None = None, load: int = 0, wall_timeout: float = 600.0,
                   topics: list[str] = EXPERIMENT_TOPICS,
                   recorder_environment: dict[str, str] | None = None) -> Episode:
    """Run the graph, record one episode of `seconds` of sim time, stop everything
    (`recorder_environment`: variables added to the recorder's, its test hooks)."""
    out.mkdir(parents=True, exist_ok=True)
    logs = {name: out / f'{name}.log' for name in ('sim', 'hybrid_controller', 'recorder')}
    nodes = [NodeProcess('sim_bridge', 'sim', {'time_mode': 'fast', 'with_belt': False,
                                               **(sim or {})}, log_path=logs['sim']),
             NodeProcess('hybrid_controller', 'hybrid_controller', {'use_sim_time': True},
                         log_path=logs['hybrid_controller']),
             NodeProcess('demo_recorder', 'recorder', {
                 'use_sim_time': True, 'output_dir': str(out / 'bags'),
                 'topics': '[' + ','.join(topics) + ']', **(recorder or {})},
                 log_path=logs['recorder'], environment=recorder_environment or {})]
    burners: list[subprocess.Popen] = []
    rclpy.init()
    client = None
    try:
        for node in nodes:
            node.start()
        client = _Client()
        # The controller first cycles on the sim's states (it then has a joint state and a
        # wrench): reset before that, the sim waits for a first command that an idle
        # controller without a wrench never sends.
        client.wait(lambda: client.tool_poses > 10, 120.0, 'the controller cycling')
        reset = json.loads(client.trigger('/sim/reset'))
        reset_ns = int(round(reset['sim_time_s'] * 1e9))
        client.wait_sim(reset_ns + 100 * STEP_NS, wall_timeout)  # the controller answers
        load_before = os.getloadavg()[0]
        burners = [subprocess.Popen(['nice', '-n', '10', sys.executable, '-c',
                                     'while True: pass']) for _ in range(load)]
        client.trigger('/recorder/start')
        recorder_pid = nodes[2].process.pid
        cpu_before = cpu_seconds(recorder_pid)
        began_wall, began_ns = time.monotonic(), client.sim_ns
        client.wait_sim(began_ns + int(round(seconds * 1e9)), wall_timeout)
        report = json.loads(client.trigger('/recorder/stop'))
        wall = time.monotonic() - began_wall
        sim_seconds = (client.sim_ns - began_ns) * 1e-9
        cpu = cpu_seconds(recorder_pid) - cpu_before
        load_after = os.getloadavg()[0]
        metrics = json.loads(client.trigger('/sim/evaluate', require=False))  # no belt
    finally:
        for burner in burners:
            burner.kill()
            burner.wait()
        if client is not None:
            client.node.destroy_node()
        rclpy.try_shutdown()
        codes = [node.stop() for node in reversed(nodes)]
    if codes != [0, 0, 0]:
        raise RuntimeError(f'node exit codes {codes}; logs in {out}')
    return Episode(Path(report['bag']), report, metrics, sim_seconds, wall, cpu, load_before,
                   load_after, logs)


def stamp_of(topic: str, message) -> int:
    stamp = message.clock if topic == '/clock' else message.header.stamp
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def bag_steps(bag: Path) -> dict[str, dict]:
    """Per sim-stamped topic, read back with rosbags: its first and last step, the steps it
    should hold between them and the distinct ones it holds, and its log times against the
    sim time; per other topic, the messages it holds."""
    stamps: dict[str, list[tuple[int, int]]] = {}
    counts: dict[str, int] = {}
    with Reader(bag) as reader:
        for connection, log_time, data in reader.messages():
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            if connection.topic in SIM_STEP_TOPICS:
                message = TYPESTORE.deserialize_cdr(data, connection.msgtype)
                stamps.setdefault(connection.topic, []).append(
                    (stamp_of(connection.topic, message), log_time))
    result = {}
    for topic, count in counts.items():
        if topic not in stamps:
            result[topic] = {'written': count}
            continue
        steps = sorted({stamp // STEP_NS for stamp, _ in stamps[topic]})
        lags = [log_time - stamp for stamp, log_time in stamps[topic]]
        missing = sorted(set(range(steps[0], steps[-1] + 1)) - set(steps))
        result[topic] = {'written': count, 'first_step': steps[0], 'last_step': steps[-1],
                         'expected_steps': steps[-1] - steps[0] + 1,
                         'steps': len(steps), 'missing_steps': missing[:20],
                         'largest_gap_s': max((b - a for a, b in zip(steps, steps[1:])),
                                              default=1) * STEP_NS * 1e-9,
                         'log_minus_stamp_ns': (min(lags), max(lags))}
    return result


def lockstep_figures(episode: Episode) -> dict:
    """expected / written / lost over the episode: per sim-stamped topic every step between
    its first and last (read back independently), per other topic its publisher's count
    (the recorder's answer, from DDS sequence numbers) against what the bag holds."""
    steps = bag_steps(episode.bag)
    expected = written = 0
    for topic, entry in steps.items():
        if 'expected_steps' in entry:
            expected += entry['expected_steps']
            written += entry['steps']
        else:
            known = episode.report['topics'].get(topic, {}).get('expected')
            expected += entry['written'] if known is None else known
            written += entry['written']
    return {'lockstep_expected': expected, 'lockstep_written': written,
            'lockstep_lost': expected - written, 'steps': steps}
