"""Data gaps: the masks, and every estimator fitting through a gap of 10 % of the data.

Synthetic truth (coloured regressors, red noise); a gap in the middle of the record. The
masked estimates must stay unbiased, with covariances that carry the precision the gap costs.
"""

import numpy as np
import pytest
from scipy import signal

from tqpipe import estimation, gaps
from tqpipe.rng import stream_rng

FS = 5.0
BAND = (0.1, 1.0)
N = 20000  # 4000 s
P = 4
THETA = np.array([2.0, -1.5, 1.0, 2.5]) * 1e-3
GAP = (1800.0, 400.0)  # s: 10 % of the record, in its middle
SEEDS = 16


def _series(seed: int):
    """(y, a) with y = aᵀθ + red noise and exactly known regressors a (p, n)."""
    rng = stream_rng(seed, "gaps")
    white = rng.standard_normal((P, N))
    a = np.cumsum(white, axis=1) * 1e-9 + white * 3e-10
    noise = signal.lfilter([1.0], [1.0, -0.9], rng.standard_normal(N)) * 2e-13
    return a.T @ THETA + noise, a


def _valid() -> np.ndarray:
    return gaps.gap_mask(np.arange(N) / FS, [GAP])


def _ls(y, a, valid=None, zero_regressors=True):
    if valid is not None and not zero_regressors:  # a gap in the data alone: the regressors left whole
        y = y * valid
        valid = None
    yy, aa = estimation.prepare(y, a, FS, BAND, valid=valid)
    weights = None if valid is None else estimation.fit_weights(valid, FS, BAND, n_parameters=P)
    return estimation.linear_estimate(yy, aa, "ls", weights=weights)


def _pulls(estimates) -> np.ndarray:
    return np.array([(e.estimate - THETA) / e.sigma() for e in estimates])


def test_masks_dilate_erode_and_ramp_as_documented():
    valid = np.ones(50, dtype=bool)
    valid[20:25] = False
    assert np.flatnonzero(~gaps.dilated(valid, 2, 3)).tolist() == list(range(18, 28))
    assert np.flatnonzero(~gaps.eroded(valid, 4)).tolist() == list(range(16, 29))
    w = gaps.ramp_weights(valid, 5)
    assert np.all(w[20:25] == 0) and np.all(w[:14] == 1) and np.all(w[31:] == 1)
    assert np.all(np.diff(w[14:20]) < 0) and np.all(np.diff(w[25:31]) > 0)  # smooth ramps into the gap
    assert gaps.variance_factor(valid.astype(float)) == pytest.approx(50 / 45)
    assert gaps.masked_fraction(valid.astype(float)) == pytest.approx(0.1)
    assert np.array_equal(gaps.gap_mask(np.arange(10.0), [(2.0, 3.0), (8.0, 5.0)]),
                          [True, True, False, False, False, True, True, True, False, False])


def test_a_mask_that_is_not_one_is_refused_naming_it():
    y, a = _series(0)
    with pytest.raises(ValueError, match="valid must be a boolean mask"):
        estimation.prepare(y, a, FS, BAND, valid=np.ones(N))
    with pytest.raises(ValueError, match="gaps leave no data"):
        gaps.variance_factor(np.zeros(10))


@pytest.fixture(scope="module")
def ls_runs():
    valid = _valid()
    runs = {"whole": [], "gap": [], "unmasked": []}
    for seed in range(SEEDS):
        y, a = _series(seed)
        runs["whole"].append(_ls(y, a))
        runs["gap"].append(_ls(y, a, valid))
        runs["unmasked"].append(_ls(y, a, valid, zero_regressors=False))
    return runs


def test_least_squares_through_a_ten_percent_gap_stays_within_two_sigma(ls_runs):
    pulls = _pulls(ls_runs["gap"])
    # each estimate within 2σ of the truth on average over its parameters, and calibrated σ over seeds
    assert np.sqrt(np.mean(pulls**2, axis=1)).max() < 2.0
    assert 0.6 < np.std(pulls) < 1.4 and abs(np.mean(pulls)) < 0.5


def test_the_gap_costs_the_precision_its_mask_predicts(ls_runs):
    weights = estimation.fit_weights(_valid(), FS, BAND, n_parameters=P)
    kappa = gaps.variance_factor(weights)
    # 400 s gap + the band-pass's settling time (~100 s) at both of its edges, of ~3800 s fitted
    assert 1.12 < kappa < 1.25
    ratio = np.array([g.sigma() / w.sigma() for g, w in zip(ls_runs["gap"], ls_runs["whole"])])
    assert np.median(ratio) == pytest.approx(np.sqrt(kappa), rel=0.05)


def test_a_gap_in_the_data_alone_is_what_the_mask_prevents(ls_runs):
    """The constructed failure: the data zeroed in the gap, the regressors not."""
    # biased toward zero by the ~10 % of y that is missing: far outside the 2σ of the masked fit
    assert np.sqrt(np.mean(_pulls(ls_runs["unmasked"]) ** 2)) > 3.0


@pytest.mark.parametrize("method", ["corrected", "iv"])
def test_the_other_time_domain_estimators_mask_the_gap(method):
    valid = _valid()
    weights = estimation.fit_weights(valid, FS, BAND, n_parameters=P)
    pulls = []
    for seed in range(6):
        y, a = _series(seed)
        yy, aa = estimation.prepare(y, a, FS, BAND, valid=valid)
        extra = {"noise_gram": np.zeros((P, P))} if method == "corrected" else {"instruments": aa}
        est = estimation.linear_estimate(yy, aa, method, weights=weights, **extra)
        assert est.variance_factor == pytest.approx(gaps.variance_factor(weights))
        pulls.append((est.estimate - THETA) / est.sigma())
    assert np.sqrt(np.mean(np.square(pulls))) < 2.0


def test_fd_through_a_ten_percent_gap_stays_within_two_sigma():
    valid = _valid()
    weights = gaps.ramp_weights(valid, int(100 * FS))
    options = estimation.FdOptions((0.1, 1.0), 2, 32, ("tukey", 0.1))
    pulls, ratios = [], []
    for seed in range(6):
        y, a = _series(seed)
        gapped = estimation.fd_estimate([y * valid], [a * valid], FS, options, weights=weights)
        whole = estimation.fd_estimate([y], [a], FS, options)
        pulls.append((gapped.estimate - THETA) / gapped.sigma)
        ratios.append(gapped.sigma / whole.sigma)
        assert gapped.variance_factor > 1.1
    assert np.sqrt(np.mean(np.square(pulls))) < 2.0
    assert np.median(ratios) == pytest.approx(np.sqrt(gapped.variance_factor), rel=0.08)
