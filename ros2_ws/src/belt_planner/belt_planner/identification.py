"""Hunt-Crossley identification: fit k, beta, lambda to (elongation, rate, force) samples.

Only samples in tension (d > 0) carry information about the model, so only those are
fitted. Levenberg-Marquardt (`scipy.optimize.least_squares(method='lm')`) takes no bounds,
so k and beta, which must be positive, are fitted as logarithms; lambda is free. Standard
errors come from the residual variance times `(J^T J)^-1` at the optimum, carried to k and
beta through the exponential (delta method). No rclpy.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import least_squares

from belt_planner.belt_model import HuntCrossley

MIN_SAMPLES = 10


class IdentificationError(ValueError):
    """The samples cannot identify the model; the message says why."""


@dataclass(frozen=True)
class Identification:
    model: HuntCrossley
    standard_errors: dict[str, float]   # k, beta, lam
    rmse: float                         # N
    r_squared: float
    samples_used: int
    samples_total: int
    converged: bool
    message: str

    def summary(self) -> dict:
        return {'k': self.model.k, 'beta': self.model.beta, 'lam': self.model.lam,
                'standard_errors': dict(self.standard_errors), 'rmse': self.rmse,
                'r_squared': self.r_squared, 'samples_used': self.samples_used,
                'samples_total': self.samples_total, 'converged': self.converged,
                'message': self.message}


def fit_hunt_crossley(elongation: np.ndarray, rate: np.ndarray, force: np.ndarray,
                      initial: HuntCrossley | None = None) -> Identification:
    """Levenberg-Marquardt fit of F = k d^beta + lambda d^beta d_dot to samples with d > 0."""
    d, d_dot, f = (np.asarray(x, dtype=float).ravel() for x in (elongation, rate, force))
    if not len(d) == len(d_dot) == len(f):
        raise IdentificationError(f'samples differ in length: {len(d)} elongations, '
                                  f'{len(d_dot)} rates, {len(f)} forces')
    finite = np.isfinite(d) & np.isfinite(d_dot) & np.isfinite(f)
    if not np.all(finite):
        raise IdentificationError(f'{int(np.sum(~finite))} of {len(d)} samples hold NaN or '
                                  f'infinite values')
    tension = d > 0.0
    used = int(np.sum(tension))
    if used == 0:
        raise IdentificationError(f'none of the {len(d)} samples is in tension (d > 0)')
    if used < MIN_SAMPLES:
        raise IdentificationError(f'only {used} samples in tension; at least {MIN_SAMPLES} '
                                  f'are needed')
    d, d_dot, f = d[tension], d_dot[tension], f[tension]
    if np.ptp(d) <= 1e-3 * np.max(d):
        raise IdentificationError('the samples in tension all have the same elongation; '
                                  'beta cannot be identified')
    if initial is None:
        # Start from the best straight line through the origin (beta = 1, no damping).
        k0 = max(float(np.dot(d, f) / np.dot(d, d)), 1e-6)
        initial = HuntCrossley(k=k0, beta=1.0, lam=0.0)
    log_d = np.log(d)

    def model(theta: np.ndarray) -> np.ndarray:
        log_k, log_beta, lam = theta
        return np.exp(np.exp(log_beta) * log_d) * (np.exp(log_k) + lam * d_dot)

    def residuals(theta: np.ndarray) -> np.ndarray:
        return model(theta) - f

    def jacobian(theta: np.ndarray) -> np.ndarray:
        log_k, log_beta, lam = theta
        beta = np.exp(log_beta)
        power = np.exp(beta * log_d)
        gain = np.exp(log_k) + lam * d_dot
        return np.column_stack([power * np.exp(log_k),
                                power * gain * log_d * beta,
                                power * d_dot])

    theta0 = np.array([math.log(initial.k), math.log(initial.beta), initial.lam])
    result = least_squares(residuals, theta0, jac=jacobian, method='lm',
                           x_scale='jac', xtol=1e-12, ftol=1e-12, max_nfev=2000)
    log_k, log_beta, lam = result.x
    fitted = HuntCrossley(k=float(np.exp(log_k)), beta=float(np.exp(log_beta)), lam=float(lam))
    residual = result.fun
    dof = max(used - 3, 1)
    variance = float(residual @ residual) / dof
    jtj = result.jac.T @ result.jac
    try:
        covariance = np.linalg.inv(jtj) * variance
        theta_errors = np.sqrt(np.maximum(np.diag(covariance), 0.0))
    except np.linalg.LinAlgError:
        theta_errors = np.full(3, np.inf)
    standard_errors = {'k': fitted.k * float(theta_errors[0]),
                       'beta': fitted.beta * float(theta_errors[1]),
                       'lam': float(theta_errors[2])}
    total = float(np.sum((f - f.mean()) ** 2))
    r_squared = 1.0 - float(residual @ residual) / total if total > 0.0 else float('nan')
    return Identification(model=fitted, standard_errors=standard_errors,
                          rmse=float(np.sqrt(np.mean(residual ** 2))), r_squared=r_squared,
                          samples_used=used, samples_total=int(len(tension)),
                          converged=bool(result.success), message=str(result.message))


def planner_parameters(identification: Identification) -> dict:
    """The fitted model as a parameter file of node `planner` (its `hunt_crossley.*`), to
    pass with `--params-file` after the installed one."""
    return {'planner': {'ros__parameters': {'hunt_crossley': {
        key: float(value) for key, value in asdict(identification.model).items()}}}}
