"""Config validation: defaults from the schema, errors naming the key."""

import pytest

from tqpipe.config import ConfigError, deep_merge, load_config, validate_config


def test_defaults_are_filled_from_the_schema():
    cfg = validate_config({})
    assert cfg["fs"] == 5.0 and cfg["duration"] == 86400.0
    assert cfg["orbit"]["radius"] == 1e8
    assert cfg["orbit"]["ranging_bias"]["magnitude"] == 3e-9


@pytest.mark.parametrize(
    "bad, key",
    [
        ({"orbit": {"radius": -1.0}}, "orbit.radius"),
        ({"variants": {"modes": ["diagonal"]}}, "variants.modes.0"),
        ({"orbit": {"eccentricity": "1e-3"}}, "orbit.eccentricity"),
        ({"fs": 0}, "fs"),
        ({"seed": 1.5}, "seed"),
    ],
)
def test_invalid_values_name_their_key(bad, key):
    with pytest.raises(ConfigError, match=rf"invalid config key {key}\b"):
        validate_config(bad)


def test_a_number_written_as_a_yaml_string_gets_a_hint(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text("orbit:\n  eccentricity: 1e-3\n")  # YAML 1.1: a string
    with pytest.raises(ConfigError, match="orbit.eccentricity.*write 1.0e-3"):
        load_config(path)


def test_override_files_deep_merge(tmp_path):
    base, over = tmp_path / "base.yaml", tmp_path / "over.yaml"
    base.write_text("duration: 100.0\norbit:\n  radius: 2.0e+8\n  eccentricity: 1.0e-3\n")
    over.write_text("orbit:\n  eccentricity: 0.0\n")
    cfg = load_config(base, over)
    assert cfg["orbit"] == {**cfg["orbit"], "radius": 2e8, "eccentricity": 0.0}
    assert cfg["duration"] == 100.0
    assert deep_merge({"a": {"b": 1, "c": 2}}, {"a": {"c": 3}}) == {"a": {"b": 1, "c": 3}}


def test_missing_config_file_is_named(tmp_path):
    with pytest.raises(ConfigError, match="nope.yaml does not exist"):
        load_config(tmp_path / "nope.yaml")


def test_channel_comparison_names_its_key():
    from tqpipe.dag.variants import check_variants

    comp = {"figures": {"channel_comparisons": {"cmp": {"variant": "single_off", "band": "hf",
                                                        "channels": ["C3_14", "C9_99"]}}}}
    with pytest.raises(ConfigError, match=r"figures.channel_comparisons.cmp.channels.1: .*C9_99"):
        check_variants(validate_config(comp))
    comp["figures"]["channel_comparisons"]["cmp"].update(channels=["C3_14", "C28_16"], band="mid")
    with pytest.raises(ConfigError, match=r"figures.channel_comparisons.cmp.band"):
        check_variants(validate_config(comp))
    comp["figures"]["channel_comparisons"]["cmp"].update(band="hf", variant="diagonal_off")
    with pytest.raises(ConfigError, match=r"figures.channel_comparisons.cmp.variant"):
        validate_config(comp)


@pytest.mark.parametrize("instrument, key", [
    ({"glitches": [{"time": 7190.0, "mosa": "12", "amplitude": 1e-9, "duration": 20.0}]}, r"instrument.glitches\[0\]"),
    ({"gaps": [{"start": 100.0, "length": 10.0}, {"start": 7200.0, "length": 10.0}]}, r"instrument.gaps\[1\].start"),
    ({"gaps": [{"start": 0.0, "length": 2000.0}, {"start": 3000.0, "length": 2000.0}]}, r"instrument.gaps:"),
])
def test_glitches_and_gaps_outside_the_record_name_their_key(instrument, key):
    from tqpipe.dag.validate import check_config

    with pytest.raises(ConfigError, match=key):
        check_config(validate_config({"duration": 7200.0, "instrument": instrument}))


def test_a_glitch_names_its_mosa_and_a_gap_its_length():
    with pytest.raises(ConfigError, match=r"instrument.glitches.0.mosa"):
        validate_config({"instrument": {"glitches": [{"time": 1.0, "mosa": "14", "amplitude": 1e-9, "duration": 1.0}]}})
    with pytest.raises(ConfigError, match=r"instrument.gaps.0.length"):
        validate_config({"instrument": {"gaps": [{"start": 1.0, "length": 0.0}]}})
