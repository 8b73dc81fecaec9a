"""Campaigns: Table I by one command (:func:`run_table1`) and one row's evaluation
(:func:`evaluate`), each output stamped with its provenance (:mod:`rta.eval.provenance`).

``run_table1(out_dir, episodes, densities, workers, backend, horizon_periods, rows)`` runs each
row (a controller name of :mod:`rta.registry`, read into a typed spec once) for ``episodes``
seeded episodes (seeds ``0 .. episodes - 1``) at each density. Every finished episode is
appended at once to ``out_dir/episodes.jsonl`` (with the commit that ran it); a restarted
campaign reads that file and runs only the episodes it lacks, so an interruption loses at most
the episodes in flight. ``campaign.json`` holds the configuration and, under ``provenance``,
one stamp per invocation. The report (:func:`rta.eval.report.write_report`) is written from
those two files.

Backends: ``local`` (a process pool of ``workers``; 1 runs in-process) or ``ray`` (the same
episodes as Ray tasks on ``ray.init(address=ray_address)``; needs the optional ``ray``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from reach.errors import InvalidInputError
from rta.eval.provenance import stamp
from rta.eval.report import PAPER_TABLE1
from rta.eval.store import RECORD_EXTRAS, _key, load_records, row_key
from rta.highway.scenarios import scenario_overrides
from rta.parallel import run_jobs
from rta.registry import SimplexSpec, Spec, build, parse

__all__ = ["ROWS", "DUMMY_ROWS", "PAPER_TABLE1", "RECORD_EXTRAS", "run_table1", "load_records", "evaluate", "row_key"]

# (row label, controller name of rta.registry); the Simplex rows are keyed with "/k<horizon>"
ROWS: tuple[tuple[str, str], ...] = (
    ("ORCA-Drive", "orca-drive"),
    ("AVO", "avo"),
    ("Attention PPO", "ppo"),
    ("DQN & IDM", "dqn-idm"),
    ("Simplex-Drive", "simplex/ppo-shield"),  # the headline: the shield-trained PPO beat the first one
    ("Simplex-Drive, first shipped PPO as AC", "simplex/ppo"),
    ("IDM/MOBIL (highway-env)", "idm-mobil"),
    ("Simplex-Drive, AVO as AC", "simplex/avo"),
    ("Attention PPO, speed-trained", "ppo-fast"),
    ("Simplex-Drive, speed-trained PPO as AC", "simplex/ppo-fast"),
    ("Simplex-Drive, filter mode", "simplex/ppo+filter"),
    ("Simplex-Drive, filter mode, speed-trained PPO as AC", "simplex/ppo-fast+filter"),
    ("Simplex-Drive, filter mode, shield-trained PPO as AC", "simplex/ppo-shield+filter"),
    ("Simplex-Drive, the BC's guard filtering ORCA-Drive's command", "simplex/ppo-shield+bcfilter"),
)
DUMMY_ROWS: tuple[tuple[str, str], ...] = (
    ("Simplex, dummy-slow AC", "simplex/dummy-slow"),
    ("Simplex, dummy-aggressive AC", "simplex/dummy-aggressive"),
)

def _run_job(job: tuple[str, Spec | None, str | None, float, int, int, str, dict[str, Any]]) -> dict[str, Any]:
    from rta.eval.episode import EpisodeRecord, run_episode

    key, spec, error, density, seed, max_steps, scenario, prov = job
    name = key.rpartition("/k")[0] if key.startswith("simplex/") else key
    ctrl = None
    if error is None:
        try:
            ctrl = build(spec, "make_controller")  # type: ignore[arg-type]
        except Exception as exc:  # a row that cannot be built is recorded, never dropped
            error = f"{type(exc).__name__}: {exc}"
    if ctrl is None:
        rec = EpisodeRecord(controller=name, density=density, seed=seed, error=error)
    else:
        rec = run_episode(ctrl, density, seed, max_steps=max_steps, env_overrides=scenario_overrides(scenario, seed))
    d = rec.to_dict()  # keeps extra["decision_ms_all"]: the row's median and p99 need every decision
    d["controller_spec"] = key
    d["scenario"] = scenario
    d["commit"], d["dirty"] = prov.get("commit"), prov.get("dirty")
    return d


def _previous_stamps(path: Path) -> list[dict[str, Any]]:
    try:
        old = json.loads(path.read_text()).get("provenance", [])
    except (OSError, json.JSONDecodeError, AttributeError):
        return []
    return list(old) if isinstance(old, list) else [old]


def run_table1(
    out_dir: str | Path,
    *,
    episodes: int = 50,
    densities: Iterable[float] = (1.0, 1.5, 2.0),
    workers: int = 1,
    backend: str = "local",
    ray_address: str | None = None,
    horizon_periods: int = 1,
    rows: Iterable[tuple[str, str]] | None = None,
    dummy: bool = True,
    max_steps: int = 200,
    scenario: str = "table2",
    progress: bool = True,
) -> dict[str, Any]:
    """Run (or resume) the campaign and write its report; returns the report dict."""
    from tqdm import tqdm

    dens = [float(d) for d in densities]
    if episodes < 1 or not dens or any(not math.isfinite(d) or d <= 0 for d in dens):
        raise InvalidInputError(f"run_table1: expected episodes >= 1 and positive densities, got {episodes}, {dens}")
    if backend not in ("local", "ray"):
        raise InvalidInputError(f"backend: expected 'local' or 'ray', got {backend!r}")
    if horizon_periods < 1 or workers < 1:
        raise InvalidInputError(f"run_table1: expected horizon >= 1 and workers >= 1, got {horizon_periods}, {workers}")
    scenario_overrides(scenario, 0)
    all_rows = list(rows) if rows is not None else list(ROWS)
    if dummy:
        all_rows += list(DUMMY_ROWS)
    keyed = [(label, name, *row_key(name, horizon_periods)) for label, name in all_rows]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    store = out / "episodes.jsonl"
    done = load_records(store)
    if store.exists() and store.stat().st_size and not store.read_bytes().endswith(b"\n"):
        # a write torn by an interruption: drop the partial line before appending
        text = store.read_text()
        store.write_text(text[: text.rfind("\n") + 1])
    meta: dict[str, Any] = {"episodes": episodes, "densities": dens, "horizon_periods": horizon_periods,
                            "scenario": scenario, "rows": all_rows, "max_steps": max_steps}
    config = {"command": "table1", **meta, "rows": [[label, key] for label, _, key, _, _ in keyed]}
    prov = stamp(config)
    meta["provenance"] = [*_previous_stamps(out / "campaign.json"), prov]
    (out / "campaign.json").write_text(json.dumps(meta, indent=1) + "\n")
    # seed-major order: an interrupted campaign leaves every row and density with (nearly) the
    # same seeds done, so a partial table still compares rows on the same episodes
    small = {k: prov[k] for k in ("commit", "dirty")}
    jobs = [(key, spec, err, d, s, max_steps, scenario, small) for s in range(episodes) for d in dens
            for _, _, key, spec, err in keyed if _key(key, d, s) not in done]
    bar = tqdm(total=len(jobs), desc=f"table1 ({len(done)} episodes already done)", unit="ep", disable=not progress)
    with store.open("a") as f:
        for _, rec in run_jobs(_run_job, jobs, workers=workers, backend=backend, ray_address=ray_address):
            f.write(json.dumps(rec) + "\n")
            f.flush()
            bar.update(1)
            bar.set_postfix_str(f"{rec['controller_spec']} d={rec['density']:g} s={rec['seed']}")
    bar.close()
    from rta.eval.report import write_report

    return write_report(out)


def _run_one(args: tuple[Spec, float, int, int, str]) -> dict[str, Any]:
    from rta.eval.episode import run_episode

    spec, density, seed, max_steps, scenario = args
    return run_episode(build(spec, "make_controller"), density, seed, max_steps=max_steps,
                       env_overrides=scenario_overrides(scenario, seed)).to_dict()


def evaluate(name: str, density: float, episodes: int, seed: int = 0, *, workers: int = 1, max_steps: int = 200,
             progress: bool = True, horizon_periods: int | None = None, scenario: str = "table2",
             intervention: str | None = None) -> dict[str, Any]:
    """``episodes`` seeded episodes (seeds ``seed, seed+1, ...``) of controller ``name`` on the
    ``scenario`` (``rta.highway.scenarios.SCENARIOS``); ``horizon_periods`` and
    ``intervention`` (``"switch"`` or ``"filter"``) for a ``simplex/...`` controller (default:
    the name's, else ``rta.simplex``'s). The result carries its ``provenance``."""
    from tqdm import tqdm

    from rta.eval.episode import record_from_dict
    from rta.eval.metrics import aggregate

    scenario_overrides(scenario, 0)  # a typed error for an unknown scenario, before any work
    if intervention is not None and not name.startswith("simplex/"):
        raise InvalidInputError(f"evaluate: intervention applies to simplex/<ac> controllers, got {name!r}")
    spec = parse(name, "make_controller", horizon_periods=horizon_periods, intervention=intervention)
    build(spec, "make_controller")  # a typed error for a controller that cannot be built, before any work
    horizon = spec.horizon_periods if isinstance(spec, SimplexSpec) else horizon_periods
    jobs = [(spec, float(density), seed + i, max_steps, scenario) for i in range(episodes)]
    by_index: dict[int, dict[str, Any]] = {}
    with tqdm(total=len(jobs), desc=f"{name} density {density}", disable=not progress, unit="ep") as bar:
        for i, r in run_jobs(_run_one, jobs, workers=workers):
            by_index[i] = r
            bar.update(1)
    results = [by_index[i] for i in range(len(jobs))]
    recs = [record_from_dict(r) for r in results]
    per_episode = []
    for r in results:
        r = dict(r)
        r["extra"] = {k: v for k, v in r.get("extra", {}).items() if k != "decision_ms_all"}
        per_episode.append(r)
    config = {"command": "evaluate", "controller": spec.name, "spec": spec.to_dict(), "density": float(density),
              "episodes": episodes, "seed": seed, "max_steps": max_steps, "scenario": scenario}
    return {"controller": name, "density": float(density), "seed": seed, "horizon_periods": horizon,
            "scenario": scenario, "intervention": intervention, "provenance": stamp(config),
            "metrics": aggregate(recs), "per_episode": per_episode}
