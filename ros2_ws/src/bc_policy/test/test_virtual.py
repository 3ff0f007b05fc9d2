"""Virtual demonstrations: polynomial fit + pure correction, degree selection, pairing."""

import numpy as np
import pytest
from numpy.polynomial import chebyshev, legendre
from scipy.spatial.transform import Rotation

from bc_policy.demonstrations import Demonstration
from bc_policy.tool_path import ToolPath
from bc_policy.virtual import FitSettings, correction_at, fit_polynomial, virtual_demonstrations

DOWN = Rotation.from_euler('x', np.pi).as_quat()


def polynomial_path(degree: int, seed: int, samples: int = 201, duration: float = 8.0,
                    noise: float = 0.0) -> ToolPath:
    """Positions a random polynomial of exactly `degree` in normalised time (decimetre
    scale, like the belt paths), as a Legendre series so the fit's basis is not given
    away, its top coefficient 5-10 mm so the top degree matters at the task's scale."""
    rng = np.random.default_rng(seed)
    times = np.linspace(0.0, duration, samples)
    x = 2.0 * times / duration - 1.0
    coefficients = rng.uniform(-0.05, 0.05, (degree + 1, 3))
    coefficients[degree] = rng.choice([-1, 1], 3) * rng.uniform(0.005, 0.01, 3)
    positions = np.column_stack([legendre.legval(x, c) for c in coefficients.T])
    positions += rng.normal(0.0, noise, positions.shape)
    return ToolPath(times, positions + [0.7, 0.0, 0.1], np.tile(DOWN, (samples, 1)))


@pytest.mark.parametrize('degree', [2, 5, 9])
def test_degree_selection_picks_the_generating_degree(degree):
    fit = fit_polynomial(polynomial_path(degree, seed=degree))
    assert fit.degree == degree
    assert fit.fit_rmse < 1e-9
    # Below the true degree the held-out error is large; from it on it is at round-off.
    assert fit.holdout_rmse[degree - 2] > 1e-5
    assert np.all(fit.holdout_rmse[degree - 1:degree + 3] < 1e-9)


def test_degree_selection_with_measurement_noise():
    """0.1 mm noise (per axis) on a degree-6 path: the held-out error flattens at the noise level
    from degree 6 on, and the lowest degree within tolerance of the best is 6."""
    fit = fit_polynomial(polynomial_path(6, seed=3, noise=1e-4))
    assert fit.degree == 6
    assert 0.5e-4 < fit.fit_rmse < 2e-4


def test_virtual_path_is_fit_plus_correction_to_numerical_precision():
    offline = polynomial_path(7, seed=11)
    # A human demonstration of other timing: the correction is known in normalised time.
    times = np.linspace(0.0, 10.0, 301)
    tau = times / times[-1]
    known_correction = np.column_stack([0.004 * np.sin(np.pi * tau) ** 2, 0.001 * tau * (1 - tau),
                                        0.008 * np.sin(np.pi * tau) ** 2])
    reference = polynomial_path(4, seed=12, samples=301, duration=10.0)
    human = Demonstration('human', ToolPath(times, reference.base_p_tool + known_correction,
                                            reference.base_q_tool),
                          reference)
    np.testing.assert_allclose(human.correction, known_correction, atol=1e-15)
    virtual = virtual_demonstrations([offline], [human], count=3, seed=0)
    for item in virtual:
        fit = item.fit
        assert fit.degree == 7
        offline_tau = offline.times / offline.duration
        expected = fit(offline_tau) + np.column_stack(
            [np.interp(offline_tau, tau, axis) for axis in known_correction.T])
        np.testing.assert_allclose(item.demonstration.corrected.base_p_tool, expected, atol=1e-12)
        # The fit of an exact degree-7 path is that path; so virtual = offline + correction.
        np.testing.assert_allclose(item.demonstration.offline.base_p_tool, offline.base_p_tool,
                                   atol=1e-12)
        np.testing.assert_allclose(item.demonstration.correction,
                                   correction_at(human, offline_tau), atol=1e-12)
        # Timing and orientations are the offline path's.
        np.testing.assert_array_equal(item.demonstration.corrected.times, offline.times)
        np.testing.assert_allclose(item.demonstration.corrected.base_q_tool, offline.base_q_tool)


def test_pairing_is_seeded_and_does_not_depend_on_the_count():
    offline = [polynomial_path(3, seed=s, samples=60) for s in range(4)]
    humans = []
    for s in range(5):
        path = polynomial_path(3, seed=100 + s, samples=60)
        shifted = ToolPath(path.times, path.base_p_tool + 0.001 * (s + 1), path.base_q_tool)
        humans.append(Demonstration(f'h{s}', shifted, path,
                                    base_p_pulley=np.array([0.5, 0.001 * s, 0.1])))
    first = virtual_demonstrations(offline, humans, count=12, seed=7)
    again = virtual_demonstrations(offline, humans, count=20, seed=7)
    other = virtual_demonstrations(offline, humans, count=12, seed=8)
    assert [v.offline_index for v in first] == [k % 4 for k in range(12)]
    pairs = [(v.offline_index, v.correction_index) for v in first]
    assert pairs == [(v.offline_index, v.correction_index) for v in again[:12]]
    assert pairs != [(v.offline_index, v.correction_index) for v in other]
    for a, b in zip(first, again):
        np.testing.assert_array_equal(a.demonstration.corrected.base_p_tool,
                                      b.demonstration.corrected.base_p_tool)
    # Each virtual path carries the constant correction of the demonstration it drew.
    # and the pulley its person corrected for.
    for v in first:
        np.testing.assert_allclose(v.demonstration.correction,
                                   0.001 * (v.correction_index + 1), atol=1e-12)
        np.testing.assert_array_equal(v.demonstration.base_p_pulley,
                                      [0.5, 0.001 * v.correction_index, 0.1])


def test_fit_uses_a_well_conditioned_basis_at_high_degree():
    """Degree 18 in normalised time: the Chebyshev fit recovers a Legendre-generated
    path to round-off (a power basis in seconds would be hopelessly ill conditioned)."""
    times = np.linspace(0.0, 8.0, 400)
    x = 2.0 * times / 8.0 - 1.0
    rng = np.random.default_rng(5)
    positions = np.column_stack([legendre.legval(x, rng.uniform(-0.05, 0.05, 19))
                                 for _ in range(3)])
    path = ToolPath(times, positions, np.tile(DOWN, (400, 1)))
    fit = fit_polynomial(path, FitSettings(max_degree=25))
    assert fit.degree == 18
    assert fit.fit_rmse < 1e-12
    assert fit.coefficients.shape == (19, 3)
    np.testing.assert_allclose(chebyshev.chebval(x, fit.coefficients).T, positions, atol=1e-12)


def test_virtual_demonstrations_need_sources():
    offline = [polynomial_path(2, seed=0, samples=40)]
    no_correction = Demonstration('h', offline[0])
    with pytest.raises(ValueError, match='known correction'):
        virtual_demonstrations(offline, [no_correction], count=1, seed=0)
    with pytest.raises(ValueError, match='offline path'):
        virtual_demonstrations([], [no_correction], count=1, seed=0)
    assert virtual_demonstrations([], [], count=0, seed=0) == []
    with pytest.raises(ValueError, match='too short'):
        fit_polynomial(polynomial_path(1, seed=0, samples=3))
