"""The SCO on small problems with known answers."""

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.optimize import minimize

from belt_planner.trajopt import ConstraintBlock, SequentialConvexOptimizer, SolverSettings


def circle_problem(radius=1.0):
    """Shortest chain of 2D points from (-2, 0) to (2, 0) that stays outside a disc."""
    T = 21
    difference = sp.diags([-np.ones(T - 1), np.ones(T - 1)], [0, 1], shape=(T - 1, T))
    hessian = 2.0 * sp.kron(difference.T @ difference, sp.eye(2))
    lower, upper = np.full(2 * T, -5.0), np.full(2 * T, 5.0)
    lower[:2] = upper[:2] = [-2.0, 0.0]
    lower[-2:] = upper[-2:] = [2.0, 0.0]

    def constraints(x, jacobians):
        points = x.reshape(T, 2)
        distance = np.linalg.norm(points, axis=1)
        values = radius - distance  # <= 0 outside the disc
        jacobian = None
        if jacobians:
            rows = np.repeat(np.arange(T), 2)
            cols = np.arange(2 * T)
            data = (-points / np.maximum(distance, 1e-9)[:, None]).ravel()
            jacobian = sp.csr_matrix((data, (rows, cols)), shape=(T, 2 * T))
        return [ConstraintBlock('disc', False, values, 1.0, 1e-4, jacobian)]

    return SequentialConvexOptimizer(hessian, lower, upper, constraints), T


def test_goes_round_an_obstacle_it_starts_inside():
    optimizer, T = circle_problem()
    seed = np.column_stack([np.linspace(-2, 2, T), np.full(T, 1e-3)]).ravel()
    result = optimizer.solve(seed)
    assert result.success and result.status == 'converged'
    points = result.x.reshape(T, 2)
    assert np.min(np.linalg.norm(points, axis=1)) > 1.0 - 1e-4
    assert result.worst_violation['disc'] <= 1e-4
    # Same optimum as an independent solver on the same (smooth) problem.
    fixed = optimizer.lower == optimizer.upper
    reference = minimize(optimizer.cost, seed, method='SLSQP',
                         bounds=list(zip(optimizer.lower, optimizer.upper)),
                         constraints=[{'type': 'ineq', 'fun': lambda x: np.linalg.norm(
                             x.reshape(T, 2), axis=1) - 1.0}], options={'maxiter': 500})
    assert reference.success and np.all(reference.x[fixed] == optimizer.lower[fixed])
    assert result.cost == pytest.approx(reference.fun, rel=0.01)
    assert result.penalty_increases >= 0 and result.iterations > 1


def test_reports_failure_when_constraints_cannot_hold():
    optimizer, T = circle_problem(radius=3.0)  # the fixed ends lie inside the disc
    result = optimizer.solve(np.zeros(2 * T))
    assert not result.success
    assert result.worst_violation['disc'] > 0.9
    assert result.penalty_increases == optimizer.settings.max_penalty_increases


def test_settings_are_validated():
    with pytest.raises(ValueError):
        SolverSettings(trust_shrink=1.5)
    with pytest.raises(ValueError):
        SolverSettings(penalty_scale=0.5)
