"""Controller loop timing: 60 s of the real `hybrid_controller` following a path on the sim.

    python bench/controller.py --json out/bench/controller.json [--seconds 60]
        [--realtime-priority 80] [--cpu N] [--cpu-dma-latency-us 0]

Starts the simulator (real time, 500 Hz, belt off), the recorder (recording the episode)
and the controller as separate processes, gives the controller a slow reference to follow for the
whole run, and reads the loop figures the controller reports on /diagnostics (last 60 s):
p99 of |period - 2 ms|, the fraction of cycles that overran their slot, the median compute
time of a cycle (its wall time from the end of its sleep to the end of its work, inputs
taken and outputs published). The baseline, in the same run, is a 500 Hz rclpy executor
timer in its own process (bench/timer_loop.py), at the controller's scheduling priority:
the period jitter a timer-driven loop would have on equal terms.

The controller runs with its real-time settings (docs/HYBRID_CONTROLLER.md), each one
a flag here (the node's own defaults leave them all off):
- `--realtime-priority` (default 80): `loop.realtime_priority`, SCHED_FIFO; the baseline
  timer gets the same; 0 = normal scheduling for both;
- `--cpu` (default the last CPU): `loop.cpu`, the loop thread's CPU. Every other process of
  the run (this one, the sim, the recorder, the baseline, the controller's other threads)
  is kept off it, as the kernel's `isolcpus=` would on a robot's computer; -1 = no pinning;
- `--cpu-dma-latency-us` (default 0): `loop.cpu_dma_latency_us`, so idle CPUs poll instead
  of halting; -1 = no request.
The run fails unless the law ran in at least 90 % of the cycles (`stepped_fraction`): a
held controller skips the law and would time a cheaper cycle. (Short holds on a joint
state that came late are the machine's load, and count against that fraction.)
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

import numpy as np
import rclpy
from bench_output import write_figures
from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from std_srvs.srv import Trigger
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from belt_common.process_graph import NodeProcess
from belt_common.qos import LATCHED_QOS, STATE_SUBSCRIBER_QOS
from belt_description.robot import load_robot_config

HERE = Path(__file__).resolve().parent
REALTIME_PRIORITY = 80  # SCHED_FIFO for the loop (the node's default is 0, normal scheduling)
MIN_STEPPED_FRACTION = 0.9  # of the cycles, for the figures to be of a following loop


def slow_reference(seconds: float) -> JointTrajectory:
    """A gentle back-and-forth of every joint from home, `seconds` long.

    Every joint goes from home to home - 0.05 rad and back (20 s a swing), which lifts the
    gripper from the grasp point (4 cm above the board) to 15 cm: the opposite direction
    would drive it into the board, and the force limit would hold the controller.
    """
    config = load_robot_config()
    message = JointTrajectory(joint_names=list(config.joint_names))
    for t in np.arange(0.0, seconds + 1.0, 0.5):
        q = config.home - 0.025 * (1.0 - np.cos(2 * np.pi * t / 20.0)) * np.ones(6)
        message.points.append(JointTrajectoryPoint(
            positions=q.tolist(), time_from_start=Duration(sec=int(t),
                                                           nanosec=int(round(t % 1 * 1e9)))))
    return message


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--json', type=Path, required=True)
    parser.add_argument('--seconds', type=float, default=60.0)
    parser.add_argument('--realtime-priority', type=int, default=REALTIME_PRIORITY)
    parser.add_argument('--cpu', type=int, default=(os.cpu_count() or 1) - 1)
    parser.add_argument('--cpu-dma-latency-us', type=int, default=0)
    args = parser.parse_args(argv)
    if args.cpu >= 0:
        # Inherited by every process started below; the controller moves its loop thread
        # (alone) onto args.cpu.
        others = os.sched_getaffinity(0) - {args.cpu}
        if not others:
            parser.error(f'--cpu {args.cpu} would leave no CPU for the other processes')
        os.sched_setaffinity(0, others)
    scratch = Path(tempfile.mkdtemp(prefix='bench_controller_'))
    load_before = os.getloadavg()[0]
    # The belt stays off: this measures the loop's timing, and the slow back-and-forth
    # reference is no belt task (with the belt it would stretch it beyond the force limit).
    nodes = [NodeProcess('sim_bridge', 'sim', {'with_belt': False}, log_path=scratch / 'sim.log'),
             NodeProcess('demo_recorder', 'recorder', {'output_dir': str(scratch / 'bags')},
                         log_path=scratch / 'recorder.log'),
             NodeProcess('hybrid_controller', 'hybrid_controller',
                         {'loop.realtime_priority': args.realtime_priority,
                          'loop.cpu': args.cpu,
                          'loop.cpu_dma_latency_us': args.cpu_dma_latency_us},
                         log_path=scratch / 'controller.log')]
    rclpy.init()
    node = rclpy.create_node('bench_controller')
    diagnostics: list[DiagnosticArray] = []
    poses: list[float] = []
    node.create_subscription(DiagnosticArray, '/diagnostics', diagnostics.append, 10)
    node.create_subscription(PoseStamped, '/hybrid_controller/tool_pose',
                             lambda m: poses.append(time.monotonic()), STATE_SUBSCRIBER_QOS)
    reference = node.create_publisher(JointTrajectory, '/planner/trajectory', LATCHED_QOS)
    baseline_json = scratch / 'timer.json'
    try:
        for process in nodes:
            process.start()
        deadline = time.monotonic() + 60.0
        while not poses and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
        if not poses:
            raise RuntimeError(f'the controller never published a tool pose; logs in {scratch}')
        client = node.create_client(Trigger, '/recorder/start')
        client.wait_for_service(timeout_sec=20.0)
        future = client.call_async(Trigger.Request())
        rclpy.spin_until_future_complete(node, future, timeout_sec=20.0)
        reference.publish(slow_reference(args.seconds + 10.0))
        baseline = subprocess.Popen([sys.executable, str(HERE / 'timer_loop.py'), '--seconds',
                                     str(args.seconds), '--json', str(baseline_json),
                                     '--realtime-priority', str(args.realtime_priority)])
        print(f'[bench] following for {args.seconds:.0f} s with the sim and the recorder '
              f'running', file=sys.stderr, flush=True)
        end = time.monotonic() + args.seconds
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.1)
        diagnostics.clear()
        while not any(s.name == 'hybrid_controller: loop' for d in diagnostics for s in d.status):
            rclpy.spin_once(node, timeout_sec=0.1)
        status = next(s for d in reversed(diagnostics) for s in d.status
                      if s.name == 'hybrid_controller: loop')
        values = {kv.key: kv.value for kv in status.values}
        if float(values['stepped_fraction']) < MIN_STEPPED_FRACTION:
            raise RuntimeError(f'the law ran in only {float(values["stepped_fraction"]):.1%} '
                               f'of the cycles (state {status.message!r}); logs in {scratch}')
        baseline.wait(timeout=args.seconds + 60.0)
        timer = json.loads(baseline_json.read_text())
    finally:
        for process in reversed(nodes):
            process.stop()
        node.destroy_node()
        rclpy.try_shutdown()
    figures = {
        'period_jitter_p99_ms': float(values['jitter_p99_ms']),
        'overrun_fraction': float(values['overrun_fraction']),
        'compute_median_ms': float(values['compute_median_ms']),
        'baseline_timer_jitter_p99_ms': timer['jitter_p99_ms'],
        'controller_state': status.message,
        'stepped_fraction': float(values['stepped_fraction']),
        'cycles': int(float(values['cycles'])),
        'rate_hz': float(values['rate_hz']),  # below 500 by the slots skipped after overruns
        'baseline_overrun_fraction': timer['overrun_fraction'],
        'realtime_priority': args.realtime_priority,
        'loop_cpu': args.cpu,
        'cpu_dma_latency_us': args.cpu_dma_latency_us,
        'baseline_realtime_priority': timer['realtime_priority'],
        'load_average_before_after': [load_before, os.getloadavg()[0]],
        'seconds': args.seconds,
    }
    write_figures(args.json, figures)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
