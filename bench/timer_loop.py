"""The controller benchmark's baseline: a 500 Hz rclpy timer loop, as a separate process.

    python bench/timer_loop.py --seconds 60 --json out.json

Spins one node whose only work is a 2 ms executor timer, records when each callback ran,
and writes the p99 of |period - 2 ms|.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import rclpy


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--json', type=Path, required=True)
    args = parser.parse_args()
    rclpy.init()
    node = rclpy.create_node('bench_timer_loop')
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
        'jitter_p99_ms': float(np.percentile(np.abs(periods - 0.002), 99) * 1e3),
        'overrun_fraction': float(np.mean(periods > 0.004))}))
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
