"""Multivariate errors-in-variables prediction of the least-squares bias (tqpipe.estimation.eiv)."""

import numpy as np
import pytest

from tqpipe import estimation
from tqpipe.estimation import eiv
from tqpipe.rng import stream_rng

N, DRAWS = 4000, 300


def _problem(seed: int):
    """Four regressors, the first three strongly correlated (as the null channel correlates the
    RX and TX regressors of a MOSA), noise on two of them only."""
    rng = stream_rng(seed, "test", "eiv")
    base = rng.standard_normal((4, N))
    mix = np.array([[1.0, 0.0, 0.0, 0.0], [0.9, 0.3, 0.0, 0.0], [0.8, 0.2, 0.4, 0.0], [0.0, 0.0, 0.0, 1.0]])
    a_x = mix @ base
    noise_level = np.array([0.6, 0.05, 0.05, 0.5])[:, None]
    theta = np.array([1.0, -0.5, 0.8, 0.7])
    return rng, a_x, noise_level, theta


def test_multivariate_prediction_matches_the_mean_ls_estimate_where_the_scalar_one_does_not():
    rng, a_x, level, theta = _problem(1)
    y_true = a_x.T @ theta
    draws = []
    for _ in range(DRAWS):
        a = a_x + level * rng.standard_normal(a_x.shape)
        draws.append(estimation.linear_estimate(y_true + 0.1 * rng.standard_normal(N), a, "ls").estimate)
    mean = np.mean(draws, axis=0)
    sem = np.std(draws, axis=0) / np.sqrt(DRAWS)
    # the noise Gram from one independent realisation of the sensing noise (the noise-only run)
    sigma_x, sigma_n = eiv.grams(a_x, level * rng.standard_normal(a_x.shape))
    predicted = eiv.predicted_estimate(sigma_x, sigma_n, theta)
    scalar = theta / (1 + np.diag(sigma_n) / np.diag(sigma_x))
    print(mean, predicted, scalar)
    # measured: |mean - predicted| <= 0.003 (sem ~0.002); the scalar form is off by up to 0.73
    assert np.all(np.abs(mean - predicted) < 0.02)
    assert np.max(np.abs(mean - scalar)) > 0.2
    everything = np.ones(4, dtype=bool)
    observed = eiv.projection(mean, theta, everything)
    assert eiv.projection(predicted, theta, everything) == pytest.approx(observed, abs=0.01)
    assert abs(eiv.projection(scalar, theta, everything) - observed) > 0.05
    assert np.all(sem < 0.01)


def test_rotations_combine_with_the_estimates_weights():
    """Two 'rotations' (independent true regressors, the same parameters): the mean of the IVW
    and of the joint combination of their LS estimates is the prediction combined the same way."""
    rng, a1, level, theta = _problem(2)
    a2 = np.roll(a1, 1, axis=0) * np.array([1.0, 2.0, 0.5, 1.0])[:, None]
    ests = {"ivw": [], "joint": []}
    weights = None
    for _ in range(100):
        fits = [estimation.linear_estimate(a.T @ theta + 0.1 * rng.standard_normal(N),
                                           a + level * rng.standard_normal(a.shape), "ls") for a in (a1, a2)]
        covs = [f.covariance(16) for f in fits]
        weights = weights or (covs, estimation.combine_joint(fits, 16)[2])  # fixed weights, as the product
        ests["ivw"].append(estimation.combine_ivw([f.estimate for f in fits], weights[0])[0])
        ests["joint"].append(estimation.combine_stacked([f.estimate for f in fits], weights[1])[0])
    grams = [eiv.grams(a, level * rng.standard_normal(a.shape)) for a in (a1, a2)]
    for comb in ("ivw", "joint"):
        predicted = eiv.combined_prediction(grams, theta, comb, weights[0], weights[1])
        assert np.all(np.abs(np.mean(ests[comb], axis=0) - predicted) < 0.02), comb
    with pytest.raises(ValueError, match="one covariance per rotation"):
        eiv.combined_prediction(grams, theta, "ivw", weights[0][:1])
    with pytest.raises(ValueError, match="'ivw' or 'joint'"):
        eiv.combined_prediction(grams, theta, "mean")


def test_without_the_noise_only_product_the_prediction_states_why():
    pred, why = eiv.subtracting_prediction([None, None], {}, "ls", "ivw", np.ones(3))
    assert pred is None and "imported lisainstrument" in why
    rng, a_x, level, theta = _problem(3)
    g = eiv.grams(a_x, level * rng.standard_normal(a_x.shape))
    pred, why = eiv.subtracting_prediction([g], {}, "corrected", "ivw", theta)
    assert pred is None and "'corrected'" in why
