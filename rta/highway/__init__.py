"""The highway-env adapter: the only package of the project that imports highway_env.

The names below load on first use, so that importing :mod:`rta.highway.adapter` (or the
evaluation, the testing strategies and the proofs, which read worlds through it) does not load
highway-env itself."""

from __future__ import annotations

from typing import Any

__all__ = [
    "make_env",
    "env_from_world",
    "TableIIHighwayEnv",
    "TABLE2_CONFIG",
    "world_from_env",
    "check_continuous_action",
    "SimplexShield",
    "MetaActionController",
    "META_ACTIONS",
    "make",
    "support",
]

_HOME = {
    "make_env": "scenario",
    "env_from_world": "scenario",
    "TableIIHighwayEnv": "scenario",
    "TABLE2_CONFIG": "scenario",
    "world_from_env": "adapter",
    "check_continuous_action": "adapter",
    "SimplexShield": "shield",
    "MetaActionController": "meta_action",
    "META_ACTIONS": "meta_action",
    "make": "factory",
    "support": "factory",
}


def __getattr__(name: str) -> Any:
    if name not in _HOME:
        raise AttributeError(f"module 'rta.highway' has no attribute {name!r}")
    import importlib

    return getattr(importlib.import_module(f"rta.highway.{_HOME[name]}"), name)
