"""JSON Schemas of the toolkit's files, and the validator the loaders use.

The schemas (draft 2020-12, the subset below) are the single definition of each format; the
loaders (:meth:`rta.trace.Trace.from_json`, which also reads the earlier ``simplex-trace`` and
``controller-trace`` formats, and :meth:`proofs.cells.Region.from_dict`) validate against them before reading, so a
malformed
file is one :class:`~reach.errors.InvalidInputError` naming the first offending key, never a
traceback. ``python -m rta.schemas DIR`` writes them as ``DIR/<name>.schema.json``
(``docs/schemas/``).

Supported keywords: ``type`` (``object``, ``array``, ``number``, ``integer``, ``boolean``,
``string``, ``null``, or a list of them), ``properties``, ``required``,
``additionalProperties`` (``false``), ``items``, ``minItems``, ``maxItems``, ``enum``,
``const``, ``minimum``, ``exclusiveMinimum``.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

from reach.errors import InvalidInputError

__all__ = ["SCHEMAS", "validate", "write"]

_NUM = {"type": "number"}
_INT = {"type": "integer"}
_VEHICLE = {
    "type": "object",
    "required": ["x_m", "y_m", "heading_rad", "speed_mps"],
    "properties": {
        "x_m": _NUM,
        "y_m": _NUM,
        "heading_rad": _NUM,
        "speed_mps": _NUM,
        "length_m": {"type": "number", "exclusiveMinimum": 0},
        "width_m": {"type": "number", "exclusiveMinimum": 0},
        "lane": _INT,
        "crashed": {"type": "boolean"},
        "vehicle_id": _INT,
    },
}
_WORLD = {
    "type": "object",
    "required": ["ego"],
    "properties": {"ego": _VEHICLE, "others": {"type": "array", "items": _VEHICLE}, "time_s": _NUM},
}
_CONTROLLER = {
    "type": "object",
    "required": ["kind"],
    "properties": {
        "kind": {"enum": ["constant", "bang-bang", "toward-nearest", "ppo", "noisy", "orca-drive", "mlp", "import"]},
        "name": {"type": "string"},
        "accel": _NUM,
        "steering": _NUM,
        "weights": {"type": "string"},
        "path": {"type": "string"},
        "method": {"type": ["string", "null"]},
    },
}
_DISTURBANCE = {
    "type": "object",
    "properties": {
        "position_error_m": {"type": "number", "minimum": 0},
        "heading_error_rad": {"type": "number", "minimum": 0},
        "speed_error_mps": {"type": "number", "minimum": 0},
        "brake_rank": {"type": ["integer", "null"], "minimum": 0},
        "brake_start_step": {"type": "integer", "minimum": 0},
        "brake_steps": {"type": "integer", "minimum": 0},
        "brake_accel_mps2": _NUM,
        "jitter_mps2": {"type": "number", "minimum": 0},
        "seed": _INT,
    },
    "additionalProperties": False,
}
_RANGE3 = {"type": "array", "items": _NUM, "minItems": 3, "maxItems": 3}
_RANGE2 = {"type": "array", "items": _NUM, "minItems": 2, "maxItems": 2}

SCHEMAS: dict[str, dict[str, Any]] = {
    "trace": {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "trace: one replayable closed-loop run (rta.trace.Trace); replay with `simplex-drive replay`",
        "type": "object",
        "required": ["kind", "controller"],
        "properties": {
            "kind": {"const": "trace"},
            "role": {"enum": ["ac", "guarded", "alone"]},
            "controller": _CONTROLLER,
            "density": {"type": "number", "exclusiveMinimum": 0},
            "seed": {"type": "integer", "minimum": 0},
            "world": _WORLD,
            "lanes": {"type": "integer", "minimum": 1},
            "disturbance": _DISTURBANCE,
            "horizon_periods": {"type": "integer", "minimum": 1},
            "steps": {"type": "integer", "minimum": 1},
            "first_command": {"type": ["array", "null"], "items": _NUM, "minItems": 2, "maxItems": 2},
            "obligation": {"type": "string"},
            "violation": {"type": "string"},
            # the monitor's configuration (rta.trace.MONITOR_FIELDS; absent: rta.trace.MONITOR_DEFAULTS)
            "intervention": {"enum": ["switch", "filter"]},
            "bc_filter": {"type": "boolean"},
            "progress_periods": {"type": ["integer", "null"], "minimum": 1},
            "creep_accel_mps2": {"type": "number", "minimum": 0},
            "block_lookahead_m": {"type": "number", "minimum": 0},
            "stall_speed_mps": {"type": "number", "minimum": 0},
            "resume_speed_mps": {"type": "number", "minimum": 0},
            "filter_iterations": {"type": "integer", "minimum": 0},
            "period_s": {"type": "number", "exclusiveMinimum": 0},
            "substeps": {"type": "integer", "minimum": 1},
        },
        "additionalProperties": False,
    },
    "simplex-trace": {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "simplex-trace: the earlier property-test trace format (read by rta.trace.Trace.from_json)",
        "type": "object",
        "required": ["kind", "density", "seed", "advanced"],
        "properties": {
            "kind": {"const": "simplex-trace"},
            "density": {"type": "number", "exclusiveMinimum": 0},
            "seed": {"type": "integer", "minimum": 0},
            "advanced": _CONTROLLER,
            "disturbance": _DISTURBANCE,
            "horizon_periods": {"type": "integer", "minimum": 1},
            "decisions": {"type": "integer", "minimum": 1},
            "world": _WORLD,
            "lanes": {"type": "integer", "minimum": 1},
            "monitored": {"type": "boolean"},
        },
        "additionalProperties": False,
    },
    "controller-trace": {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "controller-trace: the earlier counterexample format of the proof obligations "
        "(read by rta.trace.Trace.from_json)",
        "type": "object",
        "required": ["kind", "world", "controller"],
        "properties": {
            "kind": {"const": "controller-trace"},
            "world": _WORLD,
            "controller": _CONTROLLER,
            "guarded": {"type": "boolean"},
            "disturbance": _DISTURBANCE,
            "steps": {"type": "integer", "minimum": 1},
            "obligation": {"type": "string"},
            "first_command": {"type": ["array", "null"], "items": _NUM, "minItems": 2, "maxItems": 2},
            "violation": {"type": "string"},
        },
        "additionalProperties": False,
    },
    "region": {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": "region: a grid of relative states for `simplex-drive verify --region` (proofs.cells.Region); "
        "a file holds one or a list",
        "type": "object",
        "properties": {
            "kind": {"enum": ["leader", "follower"]},
            "gap_m": _RANGE3,
            "rel_speed_mps": _RANGE3,
            "ego_speed_mps": {"type": "number", "minimum": 0},
            "ego_speed_width_mps": {"type": "number", "minimum": 0},
            "lane": {"type": "integer", "minimum": 0},
            "other_lane": {"type": ["integer", "null"], "minimum": 0},
            "lane_width_m": {"type": "number", "exclusiveMinimum": 0},
            "length_m": {"type": "number", "exclusiveMinimum": 0},
            "width_m": {"type": "number", "exclusiveMinimum": 0},
            "ego_heading_rad": _RANGE2,
            "ego_offset_m": _RANGE2,
            "other_offset_m": _RANGE2,
        },
        "additionalProperties": False,
    },
}

_TYPES = {"object": dict, "array": (list, tuple), "string": str, "boolean": bool, "null": type(None)}


def _type_ok(v: Any, t: str) -> bool:
    if t == "number":
        return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v))
    if t == "integer":
        return isinstance(v, int) and not isinstance(v, bool) or (isinstance(v, float) and v.is_integer())
    return isinstance(v, _TYPES[t])


def _check(v: Any, s: dict[str, Any], path: str) -> str | None:
    if "const" in s and v != s["const"]:
        return f"{path} must be {s['const']!r}, got {v!r}"
    if "enum" in s and v not in s["enum"]:
        return f"{path} must be one of {s['enum']}, got {v!r}"
    if "type" in s:
        types = s["type"] if isinstance(s["type"], list) else [s["type"]]
        if not any(_type_ok(v, t) for t in types):
            return f"{path} must be {' or '.join(types)}, got {type(v).__name__} {str(v)[:40]!r}"
    if isinstance(v, (int, float)) and not isinstance(v, bool):
        if "minimum" in s and v < s["minimum"]:
            return f"{path} must be >= {s['minimum']}, got {v}"
        if "exclusiveMinimum" in s and not v > s["exclusiveMinimum"]:
            return f"{path} must be > {s['exclusiveMinimum']}, got {v}"
    if isinstance(v, dict):
        for k in s.get("required", []):
            if k not in v:
                return f"{path} lacks the key {k!r}"
        props = s.get("properties", {})
        for k, sub in v.items():
            if k in props:
                err = _check(sub, props[k], f"{path}.{k}")
                if err:
                    return err
            elif s.get("additionalProperties", True) is False:
                return f"{path} has an unknown key {k!r} (expected some of {sorted(props)})"
    if isinstance(v, (list, tuple)):
        if "minItems" in s and len(v) < s["minItems"]:
            return f"{path} must have at least {s['minItems']} items, got {len(v)}"
        if "maxItems" in s and len(v) > s["maxItems"]:
            return f"{path} must have at most {s['maxItems']} items, got {len(v)}"
        if "items" in s:
            for i, item in enumerate(v):
                err = _check(item, s["items"], f"{path}[{i}]")
                if err:
                    return err
    return None


def validate(obj: Any, name: str, where: str) -> None:
    """Raise :class:`InvalidInputError` (``where: ...``, one line) unless ``obj`` fits the schema
    ``name`` of :data:`SCHEMAS`."""
    if name not in SCHEMAS:
        raise InvalidInputError(f"validate: expected a schema among {sorted(SCHEMAS)}, got {name!r}")
    err = _check(obj, SCHEMAS[name], name)
    if err:
        raise InvalidInputError(f"{where}: {err} (schema docs/schemas/{name}.schema.json)")


def write(folder: str | Path) -> list[Path]:
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, s in SCHEMAS.items():
        p = out / f"{name}.schema.json"
        p.write_text(json.dumps(s, indent=1) + "\n")
        paths.append(p)
    return paths


if __name__ == "__main__":
    for p in write(sys.argv[1] if len(sys.argv) > 1 else "docs/schemas"):
        print(p)
