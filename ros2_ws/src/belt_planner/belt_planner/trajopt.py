"""TrajOpt-style sequential convex optimisation (Schulman et al. 2014) with OSQP subproblems.

Minimise a convex quadratic cost `1/2 x^T P x` subject to hard box bounds on x and
nonconvex constraints handled as l1 penalties. Three nested loops, as in trajopt_sco:
- penalty: solve, and while a constraint is violated beyond its tolerance raise the
  penalty `mu <- mu_scale * mu` (at most `max_penalty_increases` times);
- convexify: linearise every constraint at the current x; inequalities `g <= 0` become
  hinges `|g0 + J dx|+`, equalities `h = 0` absolute values `|h0 + J dx|`, each written
  with a slack variable so the subproblem is a QP;
- trust region: solve the QP inside the box `|x - x0| <= delta` (intersected with the
  bounds); accept when the true merit improves by more than `improve_ratio` of the model's
  predicted improvement (then expand the box), else shrink it and solve again.

Penalties are weighted per constraint kind (`coefficient`, per natural unit), so metres,
newtons and radians weigh comparably. No rclpy.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import osqp
import scipy.sparse as sp


@dataclass(frozen=True)
class SolverSettings:
    """Defaults from tesseract's trajopt_sco, see DESIGN.md."""
    trust_box: float = 0.1              # rad, initial half-width of the trust region
    min_trust_box: float = 1e-4
    improve_ratio: float = 0.25         # accept a step above this true/model improvement
    trust_shrink: float = 0.1
    trust_expand: float = 1.5
    initial_penalty: float = 10.0
    penalty_scale: float = 10.0
    max_penalty_increases: int = 5
    max_iterations: int = 50            # QP solves per penalty level
    min_approx_improve: float = 1e-4    # stop when the model promises less than this
    min_approx_improve_frac: float = 1e-4
    osqp_eps_abs: float = 1e-4
    osqp_eps_rel: float = 1e-6
    osqp_max_iter: int = 10000
    # OSQP's own Ruiz equilibration fights the row normalisation done here (measured: 4x
    # more ADMM iterations and less accurate answers on belt tasks), so it is off.
    osqp_scaling: int = 0
    proximal_weight: float = 0.0        # adds prox/2 |x - x0|^2 + prox/2 |s|^2 to each QP

    def __post_init__(self) -> None:
        if not (0.0 < self.trust_shrink < 1.0 < self.trust_expand):
            raise ValueError('trust_shrink must be in (0, 1) and trust_expand above 1')
        if not 0.0 < self.improve_ratio < 1.0:
            raise ValueError('improve_ratio must be in (0, 1)')
        if self.initial_penalty <= 0.0 or self.penalty_scale <= 1.0:
            raise ValueError('initial_penalty must be positive and penalty_scale above 1')
        if self.trust_box <= self.min_trust_box or self.min_trust_box <= 0.0:
            raise ValueError('trust_box must exceed min_trust_box > 0')
        if self.max_iterations < 1 or self.max_penalty_increases < 0:
            raise ValueError('max_iterations must be >= 1, max_penalty_increases >= 0')


@dataclass
class ConstraintBlock:
    """Values (and, when asked for, the Jacobian) of one kind of nonconvex constraint."""
    kind: str
    equality: bool               # h(x) = 0, else g(x) <= 0
    values: np.ndarray           # (m,) natural units
    coefficient: float           # penalty weight per natural unit
    tolerance: float             # a solution is feasible when every violation <= this
    jacobian: sp.csr_matrix | None = None  # (m, n)

    @property
    def violations(self) -> np.ndarray:
        return np.abs(self.values) if self.equality else np.maximum(self.values, 0.0)


ConstraintFunction = Callable[[np.ndarray, bool], list[ConstraintBlock]]


@dataclass
class SolveResult:
    x: np.ndarray
    success: bool                # every constraint within its tolerance
    status: str
    iterations: int              # QP subproblems solved
    penalty_increases: int
    solve_time: float            # s
    cost: float
    worst_violation: dict[str, float] = field(default_factory=dict)  # per kind, natural units


def _worst(blocks: list[ConstraintBlock]) -> dict[str, float]:
    worst: dict[str, float] = {}
    for block in blocks:
        value = float(block.violations.max()) if len(block.values) else 0.0
        worst[block.kind] = max(worst.get(block.kind, 0.0), value)
    return worst


def _feasible(blocks: list[ConstraintBlock]) -> bool:
    return all(len(b.values) == 0 or b.violations.max() <= b.tolerance for b in blocks)


class SequentialConvexOptimizer:
    """l1-penalty SCO of `1/2 x^T P x` with bounds `lower <= x <= upper`."""

    def __init__(self, cost_hessian: sp.spmatrix, lower: np.ndarray, upper: np.ndarray,
                 constraints: ConstraintFunction, settings: SolverSettings = SolverSettings()
                 ) -> None:
        self.P = sp.csc_matrix(cost_hessian)
        self.lower = np.asarray(lower, dtype=float)
        self.upper = np.asarray(upper, dtype=float)
        self.n = len(self.lower)
        if self.P.shape != (self.n, self.n) or self.upper.shape != (self.n,):
            raise ValueError('cost Hessian and bounds must match the number of variables')
        if np.any(self.lower > self.upper):
            raise ValueError('lower bounds exceed upper bounds')
        self.constraints = constraints
        self.settings = settings

    def cost(self, x: np.ndarray) -> float:
        return 0.5 * float(x @ (self.P @ x))

    def merit(self, x: np.ndarray, penalty: float) -> tuple[float, list[ConstraintBlock]]:
        blocks = self.constraints(x, False)
        return self.cost(x) + penalty * sum(b.coefficient * float(b.violations.sum())
                                            for b in blocks), blocks

    @staticmethod
    def _reachable_rows(block: ConstraintBlock, x0: np.ndarray, low: np.ndarray,
                        high: np.ndarray) -> ConstraintBlock:
        """The block without inequality rows that stay satisfied everywhere in the box.

        Such rows add nothing to the subproblem but slack variables, which slow OSQP down.
        """
        if block.equality or not len(block.values):
            return block
        jac = sp.csr_matrix(block.jacobian)
        # Largest value of the linearised g over the box, row by row.
        largest = (block.values + jac.maximum(0) @ (high - x0) + jac.minimum(0) @ (low - x0))
        keep = largest > 0.0
        return ConstraintBlock(block.kind, False, block.values[keep], block.coefficient,
                               block.tolerance, jac[keep])

    def _solve_qp(self, x0: np.ndarray, blocks: list[ConstraintBlock], penalty: float,
                  trust: float) -> tuple[np.ndarray, float] | None:
        """The convexified subproblem; returns the step's x and its model merit."""
        n = self.n
        box_low = np.maximum(self.lower, x0 - trust)
        box_high = np.minimum(self.upper, x0 + trust)
        fixed = self.lower == self.upper
        box_low[fixed], box_high[fixed] = self.lower[fixed], self.upper[fixed]
        active = [reachable for block in blocks
                  if len((reachable := self._reachable_rows(block, x0, box_low, box_high)).values)]
        slack_total = sum(len(b.values) for b in active)
        # Variables [x, s]: every linearised row gets a slack s >= 0 with g0 + J dx <= s;
        # an equality also gets -(h0 + J dx) <= s, so s >= |h0 + J dx|. Each row is divided
        # by its norm (and its slack measured in those units): rows in newtons and in metres
        # then look alike to OSQP, which otherwise needs thousands of iterations.
        A_rows, upper_rows, weights, warm_slacks, offset = [], [], [], [], 0
        for block in active:
            m = len(block.values)
            jac = sp.csr_matrix(block.jacobian)
            norms = np.sqrt(np.asarray(jac.multiply(jac).sum(axis=1)).ravel())
            norms[norms == 0.0] = 1.0
            scale = sp.diags(1.0 / norms)
            select = sp.csr_matrix((np.full(m, -1.0), (np.arange(m), offset + np.arange(m))),
                                   shape=(m, slack_total))
            jac = scale @ jac
            bound = (jac @ x0) - block.values / norms
            A_rows.append(sp.hstack([jac, select]))
            upper_rows.append(bound)
            if block.equality:
                A_rows.append(sp.hstack([-jac, select]))
                upper_rows.append(-bound)
            weights.append(penalty * block.coefficient * norms)
            warm_slacks.append(block.violations / norms)
            offset += m
        prox = self.settings.proximal_weight
        P = sp.block_diag([self.P + prox * sp.eye(n), prox * sp.eye(slack_total)], format='csc')
        q = np.concatenate([-prox * x0] + weights)
        A = sp.vstack([sp.eye(n + slack_total)] + A_rows, format='csc')
        lower = np.concatenate([box_low, np.zeros(slack_total)]
                               + [np.full(len(u), -np.inf) for u in upper_rows])
        upper = np.concatenate([box_high, np.full(slack_total, np.inf)] + upper_rows)
        solver = osqp.OSQP()
        solver.setup(P, q, A, lower, upper,
                     eps_abs=self.settings.osqp_eps_abs, eps_rel=self.settings.osqp_eps_rel,
                     max_iter=self.settings.osqp_max_iter, scaling=self.settings.osqp_scaling,
                     polishing=True,
                     warm_starting=True, verbose=False)
        solver.warm_start(x=np.concatenate([x0] + warm_slacks))
        result = solver.solve(raise_error=False)
        if result.info.status_val not in (osqp.SolverStatus.OSQP_SOLVED,
                                          osqp.SolverStatus.OSQP_SOLVED_INACCURATE):
            return None
        x = np.clip(result.x[:n], box_low, box_high)
        # Model merit: cost plus the linearised violations at x (what the slacks equal at
        # the QP optimum, but robust to the solver's tolerance).
        model = self.cost(x)
        for block in active:
            linear = block.values + block.jacobian @ (x - x0)
            violation = np.abs(linear) if block.equality else np.maximum(linear, 0.0)
            model += penalty * block.coefficient * float(violation.sum())
        return x, model

    def solve(self, x_init: np.ndarray) -> SolveResult:
        settings = self.settings
        started = time.perf_counter()
        x = np.clip(np.asarray(x_init, dtype=float), self.lower, self.upper)
        penalty = settings.initial_penalty
        trust = settings.trust_box
        iterations = 0
        status = 'penalty limit reached with constraints violated'
        for increase in range(settings.max_penalty_increases + 1):
            merit, _ = self.merit(x, penalty)
            for _ in range(settings.max_iterations):
                blocks = self.constraints(x, True)
                step = None
                while trust >= settings.min_trust_box:
                    iterations += 1
                    step = self._solve_qp(x, blocks, penalty, trust)
                    if step is None:
                        trust *= settings.trust_shrink
                        continue
                    x_new, model_merit = step
                    model_improve = merit - model_merit
                    if (model_improve < settings.min_approx_improve
                            or model_improve < settings.min_approx_improve_frac * abs(merit)):
                        step = None  # converged at this penalty: the model sees no gain
                        break
                    new_merit, _ = self.merit(x_new, penalty)
                    if (merit - new_merit) / model_improve > settings.improve_ratio:
                        x, merit = x_new, new_merit
                        trust = min(trust * settings.trust_expand, 10.0 * settings.trust_box)
                        break
                    trust *= settings.trust_shrink
                    step = None
                if step is None:
                    break
            final_blocks = self.constraints(x, False)
            if _feasible(final_blocks):
                status = 'converged'
                break
            if increase < settings.max_penalty_increases:
                penalty *= settings.penalty_scale
                trust = max(trust, settings.trust_box)  # a new penalty deserves room to move
        return SolveResult(x=x, success=_feasible(final_blocks), status=status,
                           iterations=iterations,
                           penalty_increases=increase, solve_time=time.perf_counter() - started,
                           cost=self.cost(x), worst_violation=_worst(final_blocks))
