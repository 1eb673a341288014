"""Configuration: load, deep-merge, validate against the JSON schema, fill defaults.

The schema (``tqpipe/data/config.schema.yaml``, linked from ``workflow/schemas/``) is the
single source of defaults. Validation errors name the offending key as a dotted path, e.g.
``orbit.radius``, so an invalid value fails when the DAG is built, not deep inside a job.
"""

from __future__ import annotations

import copy
import functools
import math
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

import jsonschema
import yaml

SCHEMA_NAME = "config.schema.yaml"


class ConfigError(ValueError):
    """Invalid configuration; the message names the key."""


#: libyaml's safe loader where PyYAML was built with it (the same objects, ~8x faster to parse:
#: every job reads the 40 kB schema and the TDI catalogue), else the pure-Python one
SAFE_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def parse_yaml(stream: Any) -> Any:
    """``yaml.safe_load`` of a string or open file, with libyaml's parser when present."""
    return yaml.load(stream, Loader=SAFE_LOADER)


def load_schema() -> dict:
    """The configuration schema shipped with the package."""
    text = resources.files("tqpipe").joinpath("data", SCHEMA_NAME).read_text()
    return parse_yaml(text)


def deep_merge(base: Mapping, override: Mapping) -> dict:
    """Recursive dict update: ``override`` wins, nested mappings are merged key by key."""
    out = copy.deepcopy(dict(base))
    for key, value in override.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def load_yaml(path: str | Path) -> dict:
    """Read one YAML config file; an empty file is an empty mapping."""
    path = Path(path)
    if not path.exists():
        raise ConfigError(f"config file {path} does not exist")
    try:
        data = parse_yaml(path.read_text()) or {}
    except yaml.YAMLError as exc:  # name the file, line and column (Snakemake's loader names neither)
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = " ".join(str(getattr(exc, "problem", None) or exc).split())
        raise ConfigError(f"config file {path}: YAML syntax error{at}: {problem}") from None
    if not isinstance(data, Mapping):
        raise ConfigError(f"config file {path}: top level must be a mapping, got {type(data).__name__}")
    return dict(data)


def _fill_defaults(validator_class):
    validate_properties = validator_class.VALIDATORS["properties"]

    def set_defaults(validator, properties, instance, schema):
        if isinstance(instance, dict):
            for name, sub in properties.items():
                if "default" in sub and name not in instance:
                    instance[name] = copy.deepcopy(sub["default"])
        yield from validate_properties(validator, properties, instance, schema)

    return jsonschema.validators.extend(validator_class, {"properties": set_defaults})


_Validator = _fill_defaults(jsonschema.Draft202012Validator)


def _key_path(error: jsonschema.ValidationError) -> str:
    return ".".join(str(p) for p in error.absolute_path) or "<top level>"


def check_finite(value: Any, key: str = "") -> None:
    """Refuse NaN and +-inf anywhere in ``value`` (nested mappings and lists), naming the key.

    Needed before the schema: every JSON-schema comparison with NaN is false, so ``.nan``
    would pass ``minimum``/``exclusiveMinimum`` and fail (or not) deep inside a job."""
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"invalid config key {key or '<top level>'}: {value!r} is not a finite number")
    if isinstance(value, Mapping):
        for k, v in value.items():
            check_finite(v, f"{key}.{k}" if key else str(k))
    elif isinstance(value, (list, tuple)):
        for k, v in enumerate(value):
            check_finite(v, f"{key}.{k}" if key else str(k))


@functools.lru_cache(maxsize=1)
def _schema_defaults() -> dict:
    return validate_config({})


def section_defaults(section: str) -> dict:
    """The schema's defaults of one top-level section (a fresh copy): how a library function
    called with a partial section fills the rest, so the schema stays the only source."""
    defaults = _schema_defaults()
    if section not in defaults:
        raise KeyError(f"no config section {section!r} in the schema")
    return copy.deepcopy(defaults[section])


def validate_config(config: Mapping[str, Any]) -> dict:
    """Validate ``config`` and return a copy with every schema default filled in.

    Raises :class:`ConfigError` naming the first offending key (dotted path).
    """
    check_finite(config)
    data = copy.deepcopy(dict(config))
    errors = sorted(_Validator(load_schema()).iter_errors(data), key=lambda e: list(e.absolute_path))
    if errors:
        err = errors[0]
        hint = ""
        if isinstance(err.instance, str) and err.validator == "type":
            try:
                float(err.instance)
                hint = " (YAML 1.1 reads a number like 1e-3 or 1.0e8 as a string: write 1.0e-3 or 1.0e+8)"
            except ValueError:
                pass
        more = f" (and {len(errors) - 1} more problem(s))" if len(errors) > 1 else ""
        raise ConfigError(f"invalid config key {_key_path(err)}: {err.message}{hint}{more}")
    return data


def load_config(*paths: str | Path, overrides: Mapping[str, Any] | None = None) -> dict:
    """Load and deep-merge config files in order (later wins), apply ``overrides``, validate."""
    merged: dict = {}
    for path in paths:
        merged = deep_merge(merged, load_yaml(path))
    if overrides:
        merged = deep_merge(merged, overrides)
    return validate_config(merged)
