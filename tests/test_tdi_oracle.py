"""Agreement with pytdi 2.2 (oracle only; skipped where pytdi is absent)."""

from __future__ import annotations

import numpy as np
import pytest

pytdi = pytest.importorskip("pytdi")
from pytdi import core as pcore  # noqa: E402
from pytdi import michelson  # noqa: E402
from pytdi import intervar as pintervar  # noqa: E402

from tqpipe import labels  # noqa: E402
from tqpipe.tdi import Combination, DelayModel, evaluate, eta_set, load_catalogue, on_carriers  # noqa: E402
from tqpipe.testing import toy  # noqa: E402

pytestmark = pytest.mark.oracle
FS = 5.0
N = int(1200 * FS)
MARGIN = 40  # samples dropped beyond our cut (pytdi pads its delay interpolation with zeros)


@pytest.fixture(scope="module")
def setup():
    ltt = toy.toy_delays(N, FS)
    rng = np.random.default_rng(np.random.SeedSequence([77]))
    etas = {f"eta_{m}": rng.standard_normal(N) for m in labels.MOSAS}
    raw = {f"{k}_{m}": rng.standard_normal(N) for k in ("isi", "rfi", "tmi") for m in labels.MOSAS}
    delays = {f"d_{l}": ltt[k] for k, l in enumerate(labels.LINKS)}
    return ltt, DelayModel(ltt, FS), etas, raw, delays


def _compare(ours, sl, theirs):
    a = ours[MARGIN:-MARGIN]
    b = np.asarray(theirs)[sl][MARGIN:-MARGIN]
    return np.max(np.abs(a - b)) / np.sqrt(np.mean(b ** 2))


@pytest.mark.parametrize("name, ref", [("X", michelson.X2_ETA), ("Y", michelson.Y2_ETA), ("Z", michelson.Z2_ETA)])
def test_michelson_on_eta(setup, name, ref):
    ltt, dm, etas, raw, delays = setup
    cat = load_catalogue()
    assert cat[name] == Combination(ref.components)  # same polynomials, same sign
    ours, sl = evaluate(cat[name], etas, dm, order=31)
    theirs = ref.build(delays, FS, order=5)(etas, order=31, unit="phase")
    rel = _compare(ours, sl, theirs)
    print(f"\n{name}2 on eta: max |tqpipe - pytdi| / rms = {rel:.2e}")
    assert rel < 1e-9


def test_X2_from_beatnotes(setup):
    ltt, dm, etas, raw, delays = setup
    ours, sl = evaluate(on_carriers(load_catalogue()["X"]), raw, dm, order=31)
    pmeas = {k.replace("isi_", "sci_").replace("rfi_", "ref_"): v for k, v in raw.items()}
    theirs = michelson.X2.build(delays, FS, order=5)(pmeas, order=31, unit="phase")
    rel = _compare(ours, sl, theirs)
    print(f"\nX2 from beatnotes (eta composed): {rel:.2e}")
    assert rel < 1e-9


def test_eta_definitions_match_pytdi(setup):
    ltt, dm, etas, raw, delays = setup
    pmeas = {k.replace("isi_", "sci_").replace("rfi_", "ref_"): v for k, v in raw.items()}
    for name, comb in eta_set().items():
        ours, sl = evaluate(comb, raw, dm, order=31)
        theirs = pintervar.ETA_SET[name].build(delays, FS, order=5)(pmeas, order=31, unit="phase")
        assert _compare(ours, sl, theirs) < 1e-9, name


@pytest.mark.parametrize("name", ["C3_12_r1", "C3_12_r2", "C3_14_r1"])
def test_null_channels_as_pytdi_combinations(setup, name):
    ltt, dm, etas, raw, delays = setup
    comb = load_catalogue()[name]
    ref = pcore.LISATDICombination(comb.to_components())
    ours, sl = evaluate(comb, etas, dm, order=31)
    theirs = ref.build(delays, FS, order=5)(etas, order=31, unit="phase")
    rel = _compare(ours, sl, theirs)
    print(f"\n{name}: {rel:.2e}")
    assert rel < 1e-9


def test_rotation_matches_pytdi(setup):
    comb = load_catalogue()["C3_12_r1"]
    ref = pcore.LISATDICombination(comb.to_components())
    assert Combination(ref.rotated().components) == comb.rotated()
    assert Combination(ref.reflected(1).components) == comb.reflected()
