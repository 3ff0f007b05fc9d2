"""Virtual human-corrected paths (paper III.C): polynomial fit of an offline path plus a
pure human correction. Pure numpy.

Fit. Each offline path's positions are fitted, per axis, by a Chebyshev series in
normalised time (tau in [0, 1] mapped onto the series' [-1, 1] domain, where the basis
is well conditioned even at degree 20). The degree is chosen by held-out error: every
`holdout_every`-th sample is held out, each degree from 1 to `max_degree` is fitted to
the rest, and the lowest degree whose held-out RMSE is within `tolerance` of the best one
(`best * (1 + relative) + absolute`) wins; the final fit uses every sample at that degree.
The fit replaces the offline path's positions (a "new offline path"); orientations stay
the offline path's.

Pairing. Virtual path k uses offline path `k mod n_offline` (so the offline paths are used
in turn) and the correction of demonstration `default_rng([seed, k]).integers(n)`: a
virtual path depends only on (seed, k), whatever the count. The correction is taken in
normalised time: correction(tau) of its own demonstration, linearly interpolated at the
offline path's sample times tau = t / duration. The virtual corrected path is then
`fit(tau) + correction(tau)` at the offline path's own samples and timing. Its target
pulley is the correction's demonstration's: the person corrected for that pulley, so the
corrected path belongs to it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import chebyshev

from bc_policy.demonstrations import Demonstration
from bc_policy.tool_path import ToolPath


@dataclass(frozen=True)
class FitSettings:
    max_degree: int = 20
    holdout_every: int = 5
    relative_tolerance: float = 0.05
    absolute_tolerance: float = 1e-6  # m

    def __post_init__(self) -> None:
        if self.max_degree < 1 or self.holdout_every < 2:
            raise ValueError('max_degree must be >= 1 and holdout_every >= 2')
        if self.relative_tolerance < 0.0 or self.absolute_tolerance < 0.0:
            raise ValueError('fit tolerances must not be negative')


@dataclass(frozen=True)
class PolynomialFit:
    degree: int
    coefficients: np.ndarray          # (degree + 1, 3) Chebyshev coefficients per axis
    holdout_rmse: np.ndarray          # (max_degree,) m, held-out RMSE of degrees 1..max
    fit_rmse: float                   # m, of the final fit on every sample

    def __call__(self, tau: np.ndarray) -> np.ndarray:
        return chebyshev.chebval(2.0 * np.asarray(tau, dtype=float) - 1.0,
                                 self.coefficients).T


def _fit(x: np.ndarray, positions: np.ndarray, degree: int) -> np.ndarray:
    return chebyshev.chebfit(x, positions, degree)


def fit_polynomial(path: ToolPath, settings: FitSettings = FitSettings()) -> PolynomialFit:
    """The path's positions as a Chebyshev series in normalised time, degree by held-out
    error (module docstring)."""
    tau = path.times / path.duration
    x, positions = 2.0 * tau - 1.0, path.base_p_tool
    held_out = np.zeros(len(tau), dtype=bool)
    held_out[1:-1:settings.holdout_every] = True  # keep both ends in the fit
    # A fit needs more kept samples than coefficients to say anything about held-out ones.
    max_degree = min(settings.max_degree, int(np.count_nonzero(~held_out)) - 2)
    if max_degree < 1 or not np.any(held_out):
        raise ValueError(f'a path of {len(tau)} samples is too short for a held-out fit')
    errors = np.full(settings.max_degree, np.inf)
    for degree in range(1, max_degree + 1):
        coefficients = _fit(x[~held_out], positions[~held_out], degree)
        residual = chebyshev.chebval(x[held_out], coefficients).T - positions[held_out]
        errors[degree - 1] = np.sqrt(np.mean(np.sum(residual ** 2, axis=1)))
    best = float(np.min(errors))
    threshold = best * (1.0 + settings.relative_tolerance) + settings.absolute_tolerance
    degree = int(np.flatnonzero(errors <= threshold)[0]) + 1
    coefficients = _fit(x, positions, degree)
    residual = chebyshev.chebval(x, coefficients).T - positions
    return PolynomialFit(degree, coefficients, errors,
                         float(np.sqrt(np.mean(np.sum(residual ** 2, axis=1)))))


def correction_at(demonstration: Demonstration, tau: np.ndarray) -> np.ndarray:
    """The demonstration's pure correction (N, 3) at normalised times tau."""
    own_tau = demonstration.corrected.times / demonstration.corrected.duration
    correction = demonstration.correction
    return np.column_stack([np.interp(tau, own_tau, column) for column in correction.T])


@dataclass(frozen=True)
class VirtualDemonstration:
    demonstration: Demonstration  # corrected = the virtual path, offline = the fitted path
    offline_index: int
    correction_index: int
    fit: PolynomialFit


def virtual_demonstrations(offline_paths: list[ToolPath], corrected: list[Demonstration],
                           count: int, seed: int,
                           settings: FitSettings = FitSettings()) -> list[VirtualDemonstration]:
    """`count` virtual corrected paths from the offline paths and the corrections of the
    demonstrations (module docstring for fit and pairing)."""
    if count < 0:
        raise ValueError(f'count must not be negative, got {count}')
    if count == 0:
        return []
    if not offline_paths:
        raise ValueError('virtual demonstrations need at least one offline path')
    sources = [d for d in corrected if d.offline is not None]
    if not sources:
        raise ValueError('virtual demonstrations need at least one demonstration with a '
                         'known correction (an offline reference)')
    fits: dict[int, PolynomialFit] = {}
    result = []
    for k in range(count):
        offline_index = k % len(offline_paths)
        correction_index = int(np.random.default_rng([seed, k]).integers(len(sources)))
        path = offline_paths[offline_index]
        if offline_index not in fits:
            fits[offline_index] = fit_polynomial(path, settings)
        fit = fits[offline_index]
        tau = path.times / path.duration
        fitted = ToolPath(path.times, fit(tau), path.base_q_tool)
        source = sources[correction_index]
        virtual = ToolPath(path.times, fitted.base_p_tool + correction_at(source, tau),
                           path.base_q_tool)
        result.append(VirtualDemonstration(
            Demonstration(f'virtual_{k:04d}', virtual, fitted, source.base_p_pulley),
            offline_index, correction_index, fit))
    return result
