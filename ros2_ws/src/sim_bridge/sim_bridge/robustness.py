"""Perturbed seating runs: does the belt's solve hold up where the motion goes wrong? (pure)

Each run draws a truth (belt and board as `sample_truth` randomises them) and a way to
depart from the task's seating motion, open loop in the world:
- `displaced`: every via point moved by up to `DISPLACEMENT` in radius, along the arc and
  in height (down less: the gripper would hit the flange);
- `early release`: displaced, and let go somewhere between 20 % and 95 % of the way;
- `swing`: displaced, and one via point swung `SWING_ANGLE` further round the pulley,
  enough for the strands to cross over the flange.
A run passes when its solve never reported a fault (`ElasticBelt.fault`: non-finite state, an
edge or node speed beyond its bound, tension beyond what the stretch gives); the belt may
well end up unseated, or caught on itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from belt_common.kinematics import Kinematics
from belt_description.task_board import SeatingVia, TaskBoard
from sim_bridge.seating import MotionVariant, run_motion
from sim_bridge.truth import sample_truth
from sim_bridge.world import SimWorld

KINDS = ('displaced', 'early release', 'swing')
DISPLACEMENT = 0.004   # m, largest displacement of a via point along each direction
SWING_ANGLE = (0.6, 1.2)  # rad, range of the extra swing round the pulley


@dataclass(frozen=True)
class PerturbedRun:
    index: int
    kind: str
    truth_seed: int
    fault: str | None
    success: bool
    caught_on_itself: bool
    peak_tension_n: float
    max_edge_stretch_m: float
    max_belt_speed_mps: float


def displaced(board: TaskBoard, rng: np.random.Generator, swing: bool = False,
              amount: float = DISPLACEMENT) -> TaskBoard:
    """The board with its seating motion's via points displaced at random, by up to
    `amount` (m) in each direction (and one of them swung further round, with `swing`)."""
    via = []
    swung = int(rng.integers(len(board.seating_motion.via))) if swing else -1
    for index, point in enumerate(board.seating_motion.via):
        radial, along, height = rng.uniform(-amount, amount, 3)
        angle = point.angle + along / point.radius
        if index == swung:
            angle += math.copysign(rng.uniform(*SWING_ANGLE), point.angle or 1.0)
        via.append(SeatingVia(angle=angle, radius=point.radius + radial,
                              height=point.height + (height if height > 0.0 else 0.5 * height)))
    return replace(board, seating_motion=replace(board.seating_motion, via=tuple(via)))


def perturbed_run(world: SimWorld, kinematics: Kinematics, index: int,
                  first_truth_seed: int = 100) -> PerturbedRun:
    """Run `index` of the sequence (its kind, truth and displacements follow from it)."""
    kind = KINDS[index % len(KINDS)]
    rng = np.random.default_rng([17, index])
    truth_seed = first_truth_seed + index
    world.reset(sample_truth(world.nominal_board, truth_seed))
    plan_board = displaced(world.nominal_board, rng, swing=kind == 'swing')
    variant = MotionVariant(release_fraction=float(rng.uniform(0.2, 0.95))
                            if kind == 'early release' else None)
    metrics = run_motion(world, kinematics, plan_board, variant).metrics
    return PerturbedRun(index, kind, truth_seed, metrics.get('simulation_fault'),
                        bool(metrics['success']), bool(metrics.get('caught_on_itself', False)),
                        float(world.peak_tension), float(world.max_edge_stretch),
                        float(world.max_belt_speed))
