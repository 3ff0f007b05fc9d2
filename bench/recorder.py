"""Recorder throughput: six topics at 500 Hz for 60 s through the real `recorder` node.

The recorder runs as its own process (the installed executable), the six publishers in
another (bench/rate_publisher.py), this script calls `~/start`/`~/stop` from a third. The
baseline is rosbags' rosbag2 Writer (MCAP, zstd chunks) writing the very messages the
recorder wrote, read back from its bag, in this same run.

    python bench/recorder.py [--json PATH] [--duration 60] [--rate 500]

JSON keys: messages_expected (sent by the publishers), messages_written (read back from the
bag with rosbags), dropped (expected - written), write_msgs_per_s (messages the recorder
wrote per second of its writer thread's busy time: queue to BagWriter, chunk compression,
flush and fsync), rosbags_writer_msgs_per_s (baseline, same messages, per CPU second of
its thread too), mb_per_minute (bag size, 1e6 bytes per MB, per minute recorded).
"""

from __future__ import annotations

import argparse
import json
import os
import re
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


def cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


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
    busy = float(re.search(r'writer busy ([0-9.]+) s', stopped.message).group(1))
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


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--json', type=Path, default=None, help='write the figures here')
    parser.add_argument('--duration', type=float, default=60.0)
    parser.add_argument('--rate', type=float, default=500.0)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix='recorder_bench_') as scratch:
        result = run(args.duration, args.rate, Path(scratch))
    write_figures(args.json, result)
    ok = result['dropped'] == 0 and \
        result['write_msgs_per_s'] >= 0.5 * result['rosbags_writer_msgs_per_s']
    return 0 if ok else 1


if __name__ == '__main__':
    raise SystemExit(main())
