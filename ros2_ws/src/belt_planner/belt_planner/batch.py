"""Batch generation of offline paths through randomised waypoints, written as a rosbag2 bag.

Every path of a batch is planned for the board's own target pulley through the seating
via points, each waypoint drawn uniformly in its tolerance box (`waypoints.*_tolerance`)
among the points that pass the planner's feasibility checks: the "various waypoints".

Path i of a batch with seed s uses the random stream `default_rng([s, i])`, so a path
depends only on (seed, i): the batch is reproducible whatever the number of workers or
the order they finish in. Paths are solved in worker processes (spawned, so a caller
holding DDS threads is never forked), or with `ray_address` in Ray actors of that cluster
(`belt_common.ray_cluster`; `workers` of them, one CPU each, wherever Ray places them,
each machine with this workspace set up at the same path), and written in index order,
each successful path as three messages with the same log time and header stamp,
`first_stamp_ns` (in the custom metadata) plus i milliseconds:
- `/offline/trajectory` trajectory_msgs/JointTrajectory, the timed joint path;
- `/offline/path` nav_msgs/Path, the gripper poses stamped at their times;
- `/offline/forces` std_msgs/Float64MultiArray, the predicted belt force per timestep (N).
The bag's custom metadata holds the seed, counts and the planner settings.
"""

from __future__ import annotations

import json
import multiprocessing
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from belt_common.bags import BagWriter, qos_profiles_yaml, serialize_cdr
from belt_common.joint_path import JointPath
from belt_common.messages import joint_path_to_message, path_message, time_message
from belt_common.parameter_schema import Params
from belt_common.qos import LATCHED_QOS
from belt_common.ray_cluster import ray_cluster
from belt_description.robot import load_robot_config
from belt_planner.offline_planner import OfflinePlanner
from belt_planner.problem import PlanningError

TOPICS = {'/offline/trajectory': 'trajectory_msgs/msg/JointTrajectory',
          '/offline/path': 'nav_msgs/msg/Path',
          '/offline/forces': 'std_msgs/msg/Float64MultiArray'}


@dataclass(frozen=True)
class PathResult:
    index: int
    success: bool
    message: str
    times: np.ndarray
    positions: np.ndarray
    gripper_poses: np.ndarray
    forces: np.ndarray
    solve_time: float            # s, the SCO's
    waypoint_steps: tuple[int, ...] = ()   # timestep of each waypoint (seating via point)
    plan_time: float = 0.0       # s, the whole request


@dataclass(frozen=True)
class BatchSummary:
    bag: Path
    requested: int
    written: int
    failures: dict[int, str]
    wall_time: float
    solve_times: list[float]
    paths: list[PathResult]      # every path's result, in index order


# The batch holds results, offered like the planner's latched ~/path: reliable, transient.
BATCH_QOS = qos_profiles_yaml([LATCHED_QOS])

_worker: BatchWorker | None = None  # a pool process's planner


def _init_worker(config: Params, q_start: np.ndarray) -> None:
    global _worker
    _worker = BatchWorker(config, q_start)


def plan_indexed(planner: OfflinePlanner, q_start: np.ndarray, seed: int,
                 index: int) -> PathResult:
    """Path `index` of the batch with `seed`: its waypoints drawn from (seed, index)."""
    rng = np.random.default_rng([seed, index])
    try:
        plan = planner.plan(q_start, rng=rng)
    except PlanningError as error:
        empty = np.zeros((0,))
        return PathResult(index, False, str(error), empty, empty, empty, empty, 0.0)
    return PathResult(index, plan.success, plan.message, plan.path.times, plan.path.positions,
                      plan.gripper_poses, plan.forces, plan.solve_time,
                      tuple(t for t, _ in plan.waypoints), plan.plan_time)


def _plan_in_worker(seed: int, index: int) -> PathResult:
    return _worker.plan(seed, index)


class BatchWorker:
    """A planner of a batch's paths from one start: in this process, in a pool process or
    in a Ray actor (made remote by `generate_batch`)."""

    def __init__(self, config: Params, q_start: np.ndarray) -> None:
        self.planner, self.q_start = OfflinePlanner(config), q_start

    def plan(self, seed: int, index: int) -> PathResult:
        return plan_indexed(self.planner, self.q_start, seed, index)


def forces_message(forces: np.ndarray) -> Float64MultiArray:
    message = Float64MultiArray(data=[float(f) for f in forces])
    message.layout.dim.append(MultiArrayDimension(label='timestep_force_n', size=len(forces),
                                                  stride=len(forces)))
    return message


def generate_batch(config: Params, q_start: np.ndarray, output: Path | str, *,
                   count: int | None = None, seed: int | None = None,
                   workers: int | None = None, ray_address: str | None = None,
                   progress: Callable[[int, int, int], None] | None = None) -> BatchSummary:
    """Plan `count` randomised paths from `q_start` and write the successful ones to a bag.

    `workers` processes, or Ray actors of the cluster at `ray_address` ('local', 'auto' or
    host:port). `progress(done, written, total)` is called after each path. Raises BagError
    if the bag cannot be created; failed paths are listed in the summary, never written.
    """
    count = config.batch.count if count is None else count
    seed = config.batch.seed if seed is None else seed
    workers = config.batch.workers if workers is None else workers
    if count < 1 or workers < 1:
        raise ValueError(f'count and workers must be at least 1, got {count}, {workers}')
    started = time.perf_counter()
    robot = load_robot_config()
    base_ns = time.time_ns()
    metadata = {'generator': 'belt_planner.batch', 'seed': str(seed), 'requested': str(count),
                'first_stamp_ns': str(base_ns),
                'planner_settings': json.dumps({
                    'timesteps': config.path.timesteps,
                    'force_band_n': [config.force.lower, config.force.upper],
                    'hunt_crossley': [config.hunt_crossley.k, config.hunt_crossley.beta,
                                      config.hunt_crossley.lam]})}
    failures: dict[int, str] = {}
    solve_times: list[float] = []
    results: list[PathResult] = []
    written = 0
    with BagWriter(Path(output), custom_metadata=metadata) as bag:
        for topic, msgtype in TOPICS.items():
            bag.add_topic(topic, msgtype, BATCH_QOS)

        def record(result: PathResult, done: int) -> None:
            nonlocal written
            solve_times.append(result.solve_time)
            results.append(result)
            if result.success:
                write_path(bag, result, robot.joint_names, robot.base_frame,
                           base_ns + result.index * 1_000_000)
                written += 1
            else:
                failures[result.index] = result.message
            if progress:
                progress(done, written, count)

        if ray_address is not None:
            with ray_cluster(ray_address, local_cpus=workers) as ray:
                from ray.util import ActorPool
                remote_worker = ray.remote(num_cpus=1, max_restarts=0)(BatchWorker)
                pool = ActorPool([remote_worker.remote(config, q_start) for _ in range(workers)])
                # map gives the results in index order, whichever actor finished first.
                results_in_order = pool.map(lambda actor, index: actor.plan.remote(seed, index),
                                            range(count))
                for done, result in enumerate(results_in_order, start=1):
                    record(result, done)
        elif workers == 1:
            worker = BatchWorker(config, q_start)
            for index in range(count):
                record(worker.plan(seed, index), index + 1)
        else:
            context = multiprocessing.get_context('spawn')
            with ProcessPoolExecutor(workers, mp_context=context, initializer=_init_worker,
                                     initargs=(config, q_start)) as pool:
                futures = [pool.submit(_plan_in_worker, seed, index) for index in range(count)]
                # Collected in index order, so the bag's order never depends on the workers.
                for done, future in enumerate(futures, start=1):
                    record(future.result(), done)
    return BatchSummary(Path(output), count, written, failures, time.perf_counter() - started,
                        solve_times, results)


def write_path(bag: BagWriter, result: PathResult, joint_names: tuple[str, ...],
               frame_id: str, stamp_ns: int) -> None:
    """The three messages of one path, tied together by log time and header stamp."""
    trajectory = joint_path_to_message(JointPath(result.times, result.positions), joint_names)
    trajectory.header.stamp = time_message(stamp_ns)
    trajectory.header.frame_id = frame_id
    path = path_message(result.gripper_poses, result.times, frame_id, stamp_ns)
    bag.write('/offline/trajectory', stamp_ns, serialize_cdr(trajectory))
    bag.write('/offline/path', stamp_ns, serialize_cdr(path))
    bag.write('/offline/forces', stamp_ns, serialize_cdr(forces_message(result.forces)))
