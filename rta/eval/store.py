"""A campaign's store of episodes: ``episodes.jsonl``, one record per line, keyed by the row's
name (:func:`row_key`), the density and the seed."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from reach.errors import InvalidInputError
from rta.registry import SimplexSpec, Spec, parse

__all__ = ["RECORD_EXTRAS", "row_key", "load_records"]


#: what an episode record holds besides :class:`rta.eval.episode.EpisodeRecord`'s fields
RECORD_EXTRAS = ("controller_spec", "scenario", "commit", "dirty")


def row_key(name: str, horizon: int) -> tuple[str, Spec | None, str | None]:
    """A row's key in ``episodes.jsonl`` (``simplex/<ac>.../k<K>``, else the canonical name),
    its spec, and the error that keeps it from being built (``None``: none)."""
    try:
        spec = parse(name, "make_controller", horizon_periods=horizon)
    except InvalidInputError as exc:
        return (f"{name}/k{horizon}" if name.startswith("simplex/") else name), None, f"InvalidInputError: {exc}"
    return (spec.key if isinstance(spec, SimplexSpec) else spec.name), spec, None


def _key(controller: str, density: float, seed: int) -> str:
    return f"{controller}|{density:g}|{seed}"


def load_records(path: Path) -> dict[str, dict[str, Any]]:
    """The episodes already in ``episodes.jsonl`` (a torn last line, from an interrupted
    write, is ignored)."""
    out: dict[str, dict[str, Any]] = {}
    if not path.exists():
        return out
    for line in path.read_text().splitlines():
        try:
            r = json.loads(line)
        except json.JSONDecodeError:
            continue
        out[_key(r["controller_spec"], float(r["density"]), int(r["seed"]))] = r
    return out


