"""Truth and nominal: how the simulated cell differs from the planner's model.

The planner works with the nominal task board and belt. The simulated world is built from a
`Truth` drawn with a seed: the target pulley sits a few millimetres off its nominal place,
and the belt's rest length, stiffness, damping and friction differ from their nominal
values, as a real cell's do. The truth is published for evaluation only.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from belt_description.task_board import TaskBoard

# Nominal belt: 4 mm polyurethane round belt. EA from a tensile modulus of about 48 MPa over
# the 12.6 mm^2 cross-section; loop stiffness k = EA / L = 1500 N/m for the 400 mm loop.
NOMINAL_AXIAL_STIFFNESS = 600.0   # N
NOMINAL_DAMPING = 5000.0          # N s/m^2, Hunt-Crossley lambda of F = k d + lambda d d_dot
NOMINAL_FRICTION = 0.6            # polyurethane on aluminium


@dataclass(frozen=True)
class Randomisation:
    """Spreads of the truth around nominal (uniform draws)."""
    target_offset_radius: float = 0.002  # m, target pulley offset in the board plane (disc)
    # m, board frame: how far the cell's target pulley really sits from where its model
    # puts it, the same in every draw (the disc is added to it)
    target_offset_bias_x: float = 0.0
    target_offset_bias_y: float = 0.0
    rest_length_spread: float = 0.01     # relative, +-
    stiffness_spread: float = 0.2        # relative, +-
    damping_spread: float = 0.3          # relative, +-
    friction_spread: float = 0.2         # absolute, +-
    # Draws that leave the seated belt with less stretch than this are drawn again: such a
    # belt would hang loose on the pulleys and no motion could seat it (a faulty part).
    min_seated_stretch: float = 0.002

    def __post_init__(self) -> None:
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if field.name.startswith('target_offset_bias'):
                if not (math.isfinite(value) and abs(value) <= 0.01):
                    raise ValueError(f'randomisation {field.name} must be within +-0.01 m, '
                                     f'got {value}')
            elif not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f'randomisation {field.name} must be finite and >= 0, '
                                 f'got {value}')
        if self.rest_length_spread >= 0.1 or self.stiffness_spread >= 0.9:
            raise ValueError('rest_length_spread must be < 0.1 and stiffness_spread < 0.9')


@dataclass(frozen=True)
class Truth:
    seed: int | None                # None: the nominal world
    target_offset: np.ndarray       # m, (x, y) of the target pulley in the board frame
    rest_length: float              # m
    axial_stiffness: float          # N (EA)
    damping: float                  # N s/m^2
    friction: float

    def to_dict(self) -> dict:
        return {'seed': self.seed,
                'target_offset_m': [float(v) for v in self.target_offset],
                'rest_length_m': self.rest_length,
                'axial_stiffness_n': self.axial_stiffness,
                'loop_stiffness_n_per_m': self.axial_stiffness / self.rest_length,
                'damping_n_s_per_m2': self.damping,
                'friction': self.friction}


def nominal_truth(board: TaskBoard) -> Truth:
    return Truth(None, np.zeros(2), board.belt.loop_length, NOMINAL_AXIAL_STIFFNESS,
                 NOMINAL_DAMPING, NOMINAL_FRICTION)


def true_board(board: TaskBoard, truth: Truth) -> TaskBoard:
    """The task board as it really is: the target pulley moved by the truth's offset."""
    return board.with_target_offset(truth.target_offset)


def sample_truth(board: TaskBoard, seed: int,
                 randomisation: Randomisation = Randomisation()) -> Truth:
    """Draw the truth for `seed` (deterministic: same seed, same truth)."""
    rng = np.random.default_rng(seed)
    spread = randomisation
    while True:
        radius = spread.target_offset_radius * math.sqrt(rng.uniform())
        angle = rng.uniform(0.0, 2.0 * math.pi)
        truth = Truth(
            seed=seed,
            target_offset=(np.array([spread.target_offset_bias_x, spread.target_offset_bias_y])
                           + radius * np.array([math.cos(angle), math.sin(angle)])),
            rest_length=board.belt.loop_length * (1.0 + rng.uniform(-1, 1)
                                                  * spread.rest_length_spread),
            axial_stiffness=NOMINAL_AXIAL_STIFFNESS * (1.0 + rng.uniform(-1, 1)
                                                       * spread.stiffness_spread),
            damping=NOMINAL_DAMPING * (1.0 + rng.uniform(-1, 1) * spread.damping_spread),
            friction=max(0.05, NOMINAL_FRICTION + rng.uniform(-1, 1) * spread.friction_spread))
        seated = true_board(board, truth).seated_path_length()
        if seated / truth.rest_length - 1.0 >= spread.min_seated_stretch:
            return truth
