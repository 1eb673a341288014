"""One source of defaults: the config schema. No module writes a second copy, and what a
library function fills into a partial section is exactly the schema's default."""

import ast
from pathlib import Path

import tqpipe
from tqpipe.physics import instrument, noise, orbits
from tqpipe.config import section_defaults, validate_config

SRC = Path(tqpipe.__file__).parent


def _module_default_literals() -> list[str]:
    """Module-level assignments of a literal dict to a name that says DEFAULT."""
    found = []
    for path in sorted(SRC.rglob("*.py")):
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in tree.body:
            targets = node.targets if isinstance(node, ast.Assign) else [node.target] \
                if isinstance(node, ast.AnnAssign) and node.value is not None else []
            value = node.value if isinstance(node, (ast.Assign, ast.AnnAssign)) else None
            for t in targets:
                if isinstance(t, ast.Name) and "DEFAULT" in t.id.upper() and isinstance(value, ast.Dict):
                    found.append(f"{path.relative_to(SRC)}:{node.lineno} {t.id}")
    return found


def test_no_module_writes_its_own_defaults():
    assert _module_default_literals() == []


def test_the_scan_finds_a_literal_default(tmp_path, monkeypatch):
    (tmp_path / "fake.py").write_text("X_DEFAULTS = {'a': 1}\n")
    monkeypatch.setattr(__import__(__name__), "SRC", tmp_path)
    assert _module_default_literals() == ["fake.py:1 X_DEFAULTS"]


def test_library_fill_in_is_the_schema_default():
    full = validate_config({})
    assert section_defaults("instrument") == full["instrument"]
    assert instrument.merge("instrument", None) == full["instrument"]
    assert instrument.merge("ttl", {}) == full["ttl"]
    assert noise.resolve_config(None) == full["noise"] == noise.DEFAULT_CONFIG
    for name, src in noise.SOURCES.items():
        assert src.level == full["noise"][name]["level"]
        assert src.f_knee == full["noise"][name].get("f_knee")
    assert noise.F_MIN == full["noise"]["f_min"]
    assert orbits.OrbitParams.from_config({}) == orbits.OrbitParams.from_config(full["orbit"])
    # a partial nested section keeps the other defaults
    assert instrument.merge("instrument", {"modulation_frequency": {"left": 1.0e9}})["modulation_frequency"] == \
        {"left": 1.0e9, "right": full["instrument"]["modulation_frequency"]["right"]}
