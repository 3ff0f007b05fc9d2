"""The graph plans, follows and records a path on the simulated UR10e (the demo's figures)."""

import json
import subprocess

from belt_description.process_graph import executable_path
from demo_recorder.recorder import DEFAULT_TOPICS


def test_demo_follows_the_plan_and_records_it(tmp_path):
    demo = subprocess.run([str(executable_path('sim_bridge', 'demo')), '--output-dir',
                           str(tmp_path), '--timeout', '60'], capture_output=True, text=True,
                          timeout=240)
    assert demo.returncode == 0, demo.stdout + demo.stderr
    summary = json.loads((tmp_path / 'summary.json').read_text())
    assert summary['final_position_error_mm'] < 2.0
    assert summary['path_deviation_rms_mm'] < 2.0
    assert summary['tool_pose_samples'] > 100
    assert all(code == 0 for code in summary['exit_codes'].values())
    # The episode bag reads back identically through rosbags and the mcap library, with a
    # connection for every configured topic that has a publisher in this graph, and the
    # recorder keeps the sim's 500 Hz joint states (it used to drop samples above ~1500 msg/s).
    by_rosbags, by_mcap = summary['messages']['rosbags'], summary['messages']['mcap']
    assert {topic: n for topic, n in by_rosbags.items() if n} == by_mcap
    assert {'/joint_states', '/hybrid_controller/tool_pose', '/planner/trajectory',
            '/planner/path'} <= set(by_rosbags) <= set(DEFAULT_TOPICS)
    assert sum(by_mcap.values()) > 100
    # The sim itself publishes somewhat below 500 Hz when the machine is loaded (measured
    # 449-500 Hz here); what the recorder receives it writes.
    assert summary['recorded_joint_states_hz'] > 400.0
    assert 'dropped 0' in summary['recorder']
