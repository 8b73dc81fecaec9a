"""The named scenarios every command takes (``--scenario``): ``make_env`` overrides by name.

* ``table2``: the paper's Table II scenario as it is;
* ``blocked-lane``: two crashed vehicles standing in the ego's lane ahead.

Imports nothing of highway-env (the names are checked before an environment is made).
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any

from reach.errors import InvalidInputError

__all__ = ["SCENARIOS", "scenario_overrides"]

#: scenario name -> ``make_env`` keyword overrides
SCENARIOS: MappingProxyType[str, dict[str, Any]] = MappingProxyType({
    "table2": {},
    "blocked-lane": {"blocked_lane": True},
})


def scenario_overrides(scenario: str, seed: int = 0) -> dict[str, Any]:
    """``make_env`` overrides of a named scenario (:data:`SCENARIOS`); ``seed`` is accepted for
    scenarios that depend on it (none do yet)."""
    if scenario not in SCENARIOS:
        raise InvalidInputError(f"scenario: expected one of {list(SCENARIOS)}, got {scenario!r}")
    return dict(SCENARIOS[scenario])
