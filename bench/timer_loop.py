"""The controller benchmark's baseline: a 500 Hz rclpy timer loop, as a separate process.

    python bench/timer_loop.py --seconds 60 --json out.json [--realtime-priority 80]

Spins one node whose only work is a 2 ms executor timer, records when each callback ran,
and writes the p99 of |period - 2 ms|. With a priority the spinning thread runs under
SCHED_FIFO, as the controller's loop thread does, so the two compare on equal terms.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import rclpy

from belt_common.realtime import request_realtime_priority


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--json', type=Path, required=True)
    parser.add_argument('--realtime-priority', type=int, default=0)
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node('bench_timer_loop')
    refused = request_realtime_priority(args.realtime_priority)  # after the DDS threads start
    if refused:
        print(f'[timer_loop] {refused}', flush=True)
    stamps: list[float] = []
    node.create_timer(0.002, lambda: stamps.append(time.monotonic()))
    deadline = time.monotonic() + args.seconds
    try:
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.01)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    periods = np.diff(stamps)
    args.json.write_text(json.dumps({
        'cycles': len(stamps),
        'realtime_priority': 0 if refused else args.realtime_priority,
        'jitter_p99_ms': float(np.percentile(np.abs(periods - 0.002), 99) * 1e3),
        'overrun_fraction': float(np.mean(periods > 0.004))}))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
