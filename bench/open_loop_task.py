"""Open-loop check of the nominal task in the sim: a hand-made carry, release, evaluate.

    source scripts/env.sh && python bench/open_loop_task.py --json out/open_loop_task.json

From the start (belt looped on the large pulley, gripper at the grasp point, tool z down)
the gripper follows straight lines through hand-picked points in the board frame: above and
beyond the small pulley, down its far side, to the task's goal point in the groove plane;
joint targets come from IK every 0.1 mm of path at `--speed`. Then it releases the belt,
waits a second, and asks the evaluator. Prints and writes the evaluator's metrics, the peak
tension and where the belt ended up.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from belt_description.kinematics import Kinematics
from sim_bridge.truth import nominal_truth
from sim_bridge.world import SimWorld

# Board-frame gripper points after the grasp point (m): over and beyond the small pulley
# (centre (0.065, 0), flange top 35.5 mm), down its far side, then the goal.
WAYPOINTS = ((0.090, 0.0, 0.070), (0.095, 0.0, 0.035))


def carry(world: SimWorld, kinematics: Kinematics, speed: float) -> list[dict]:
    board = world.board
    pose = kinematics.frame_pose(kinematics.config.home)
    to_base = board.base_T_board
    points = [pose[:3, 3]] + [to_base[:3, :3] @ np.array(p) + to_base[:3, 3]
                              for p in WAYPOINTS] + [board.base_p_goal]
    q = kinematics.config.home.copy()
    log = []
    for start, end in zip(points[:-1], points[1:]):
        steps = max(2, int(np.linalg.norm(end - start) / (speed * world.timestep)))
        for fraction in np.linspace(0.0, 1.0, steps)[1:]:
            pose[:3, 3] = start + (end - start) * fraction
            q = kinematics.solve_ik(pose, q).q
            world.command(q)
            world.step()
        log.append({'reached_m': [round(v, 4) for v in world.gripper_position()],
                    'tension_n': world.belt.tension()})
    return log


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--json', type=Path, required=True)
    parser.add_argument('--speed', type=float, default=0.05, help='gripper speed (m/s)')
    args = parser.parse_args()
    world = SimWorld(truth=None)
    world.reset(nominal_truth(world.nominal_board))
    legs = carry(world, Kinematics(), args.speed)
    at_goal = world.evaluate(40.0)
    world.release()
    for _ in range(500):
        world.step()
    metrics = world.evaluate(40.0)
    result = {'success': metrics['success'], 'peak_tension_n': metrics['peak_tension_n'],
              'legs': legs, 'at_goal_before_release': at_goal, 'after_release': metrics}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(result, indent=2))
    print(json.dumps({key: result[key] for key in ('success', 'peak_tension_n', 'legs')},
                     indent=2))
    print('at goal:', {k: at_goal[k] for k in ('seated_target', 'loops_other',
                                              'small_nodes_in_groove', 'large_nodes_in_groove',
                                              'max_height_off_groove_plane_m', 'tension_n')})
    print('after release:', {k: metrics[k] for k in ('seated', 'small_nodes_in_groove',
                                                    'large_nodes_in_groove')})
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
