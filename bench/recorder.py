"""Recorder throughput and completeness through the real `recorder` node.

1. Six topics at 500 Hz for 60 s: the recorder runs as its own process (the installed
   executable), the six publishers in another (bench/rate_publisher.py), this script calls
   `~/start`/`~/stop` from a third. The baseline is rosbags' rosbag2 Writer (MCAP, zstd
   chunks) writing the very messages the recorder wrote, read back from its bag, in this
   same run.
2. A lockstep episode: the sim in fast mode (belt off: its fastest pace) in lockstep with
   the hybrid controller, the recorder on sim time with the experiment's topics, 60 s of
   sim time (belt_bringup.lockstep_episode), optionally with `--load N` busy processes.

    python bench/recorder.py [--json PATH] [--duration 60] [--rate 500]
        [--lockstep-duration 60] [--load 0]

JSON keys: messages_expected (sent by the publishers), messages_written (read back from the
bag with rosbags), dropped (expected - written), write_msgs_per_s (messages the recorder
wrote per second of its writer thread's busy time: queue to BagWriter, chunk compression,
flush and fsync), rosbags_writer_msgs_per_s (baseline, same messages, per CPU second of
its thread too), mb_per_minute (bag size, 1e6 bytes per MB, per minute recorded);
lockstep_expected / lockstep_written / lockstep_lost (every sim step between a sim-stamped
topic's first and last message, read back with rosbags, plus the controller's messages by
its publisher's count), lockstep_sim_s, lockstep_real_time_factor, lockstep_recorder_waits
and lockstep_recorder_wait_s (how often and how long the sim waited for the recorder),
lockstep_recorder_cpu (share of one core), lockstep_load (load average before, after, and
the busy processes added), lockstep_complete (the recorder's own verdict).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import rclpy
from bench_output import write_figures
from rosbags.rosbag2 import CompressionFormat, CompressionMode, Reader, StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from std_srvs.srv import Trigger

from belt_bringup.lockstep_episode import cpu_seconds, lockstep_figures, record_episode
from belt_common.process_graph import NodeProcess

HERE = Path(__file__).resolve().parent


def call(node, name: str, timeout: float = 30.0) -> Trigger.Response:
    client = node.create_client(Trigger, name)
    if not client.wait_for_service(timeout_sec=timeout):
        raise RuntimeError(f'{name} did not come up')
    future = client.call_async(Trigger.Request())
    rclpy.spin_until_future_complete(node, future, timeout_sec=timeout)
    if not future.done():
        raise RuntimeError(f'{name} did not answer')
    return future.result()


def rosbags_baseline(bag: Path, scratch: Path) -> tuple[int, float]:
    """Messages and msgs/s of rosbags' Writer writing `bag`'s messages (in memory first).

    Per CPU second of this thread, as the recorder's figure is, so that both sides are
    measured alike and the load of the shared machine does not decide the ratio.
    """
    typestore = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader:
        topics = {c.topic: c.msgtype for c in reader.connections}
        messages = [(c.topic, t, bytes(data)) for c, t, data in reader.messages()]
    began = time.thread_time()
    writer = Writer(scratch / 'rosbags_baseline', version=9, storage_plugin=StoragePlugin.MCAP)
    writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.open()
    connections = {topic: writer.add_connection(topic, msgtype, typestore=typestore)
                   for topic, msgtype in topics.items()}
    for topic, stamp, data in messages:
        writer.write(connections[topic], stamp, data)
    writer.close()
    return len(messages), len(messages) / (time.thread_time() - began)


def run(duration: float, rate: float, scratch: Path) -> dict:
    load_before = os.getloadavg()
    recorder = NodeProcess('demo_recorder', 'recorder', {'output_dir': str(scratch / 'bags')},
                           log_path=scratch / 'recorder.log').start()
    rclpy.init()
    node = rclpy.create_node('recorder_bench')
    try:
        started = call(node, '/recorder/start')
        if not started.success:
            raise RuntimeError(started.message)
        cpu_before = cpu_seconds(recorder.process.pid)
        publisher = subprocess.run(
            [sys.executable, str(HERE / 'rate_publisher.py'), '--rate', str(rate),
             '--duration', str(duration)], capture_output=True, text=True,
            timeout=duration + 120)
        if publisher.returncode != 0:
            raise RuntimeError(publisher.stderr)
        sent = json.loads(publisher.stdout.strip().splitlines()[-1])
        time.sleep(1.0)  # the last messages reach the recorder
        cpu_used = cpu_seconds(recorder.process.pid) - cpu_before
        stopped = call(node, '/recorder/stop')
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        recorder.stop()
    if not stopped.success:
        raise RuntimeError(stopped.message)
    busy = json.loads(stopped.message)['writer_busy_s']
    bag = next((scratch / 'bags').iterdir())
    with Reader(bag) as reader:
        written = sum(1 for _ in reader.messages())
    _, baseline = rosbags_baseline(bag, scratch)
    size = sum(path.stat().st_size for path in bag.iterdir())
    result = {
        'messages_expected': sent['messages_sent'],
        'messages_written': written,
        'dropped': sent['messages_sent'] - written,
        'write_msgs_per_s': written / busy,
        'rosbags_writer_msgs_per_s': baseline,
        'mb_per_minute': size / 1e6 / (duration / 60.0),
    }
    print(f"[bench] publisher: {sent}", file=sys.stderr)
    print(f"[bench] recorder: {stopped.message}", file=sys.stderr)
    print(f'[bench] recorder CPU {cpu_used:.1f} s over {duration:.0f} s '
          f'({100 * cpu_used / duration:.0f} % of one core); load average before '
          f'{load_before[0]:.2f}, after {os.getloadavg()[0]:.2f}; write/baseline ratio '
          f'{result["write_msgs_per_s"] / baseline:.2f}', file=sys.stderr)
    return result


def run_lockstep(seconds: float, load: int, scratch: Path) -> dict:
    episode = record_episode(scratch / 'lockstep', seconds, load=load)
    figures = lockstep_figures(episode)
    result = {key: figures[key] for key in ('lockstep_expected', 'lockstep_written',
                                            'lockstep_lost')}
    result.update({
        'lockstep_sim_s': round(episode.sim_seconds, 3),
        'lockstep_real_time_factor': round(episode.real_time_factor, 3),
        'lockstep_recorder_waits': episode.sim_metrics['recorder_waits'],
        'lockstep_recorder_wait_s': episode.sim_metrics['recorder_wait_s'],
        'lockstep_recorder_cpu': round(episode.recorder_cpu_s / episode.wall_seconds, 3),
        'lockstep_load': {'before': round(episode.load_before, 2),
                          'after': round(episode.load_after, 2), 'busy_processes': load},
        'lockstep_complete': episode.report['complete'],
    })
    print(f"[bench] lockstep: {result}; recorder answer: expected {episode.report['expected']}"
          f", received {episode.report['received']}, lost {episode.report['lost']}; "
          f"per topic {json.dumps(figures['steps'])}", file=sys.stderr)
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--json', type=Path, default=None, help='write the figures here')
    parser.add_argument('--duration', type=float, default=60.0)
    parser.add_argument('--rate', type=float, default=500.0)
    parser.add_argument('--lockstep-duration', type=float, default=60.0,
                        help='sim seconds of the lockstep episode (0: skip it)')
    parser.add_argument('--load', type=int, default=0,
                        help='busy processes competing with the lockstep episode')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix='recorder_bench_') as scratch:
        result = run(args.duration, args.rate, Path(scratch))
        if args.lockstep_duration > 0:
            result.update(run_lockstep(args.lockstep_duration, args.load, Path(scratch)))
    write_figures(args.json, result)
    ok = result['dropped'] == 0 and \
        result['write_msgs_per_s'] >= 0.5 * result['rosbags_writer_msgs_per_s'] and \
        result.get('lockstep_lost', 0) == 0
    return 0 if ok else 1


if __name__ == '__main__':
    raise SystemExit(main())
