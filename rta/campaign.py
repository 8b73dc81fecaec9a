"""Table I reproduced by one command: every row on the same seeds, resumable, with a report.

``run_table1(out_dir, episodes, densities, workers, backend, horizon_periods, rows)`` runs
each row (a controller name of :mod:`rta.evaluation`) for ``episodes`` seeded episodes
(seeds ``0 .. episodes - 1``) at each density. Every finished episode is appended at once to
``out_dir/episodes.jsonl``; a restarted campaign reads that file and runs only the episodes
it lacks, so an interruption loses at most the episodes in flight. The report
(:func:`write_report`) is written from that file: ``table1.json`` (every row's metrics and
per-episode records), ``table1.md`` (the paper's layout, the paper's figures beside ours),
``table1.csv`` and PNG plots.

Backends: ``local`` (a process pool of ``workers``; 1 runs in-process) or ``ray`` (the same
episodes as Ray tasks on ``ray.init(address=ray_address)``; needs the optional ``ray``).
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from reach.errors import InvalidInputError
from rta.parallel import run_jobs

__all__ = ["ROWS", "DUMMY_ROWS", "PAPER_TABLE1", "run_table1", "write_report", "load_records"]

# (row label, controller name in rta.evaluation); the Simplex rows get "/k<horizon>" appended
ROWS: tuple[tuple[str, str], ...] = (
    ("ORCA-Drive", "orca-drive"),
    ("AVO", "avo"),
    ("Attention PPO", "ppo"),
    ("DQN & IDM", "dqn-idm"),
    (
        "Simplex-Drive",
        "simplex/ppo-shield",
    ),  # the headline: the shield-trained PPO beat the first one (docs/results.md)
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

# The paper's Table I: (target lane rate, collision rate, avg speed, min dist, avg min dist)
PAPER_TABLE1: dict[float, dict[str, tuple[float, float, float, float, float]]] = {
    1.0: {"ORCA-Drive": (0.90, 0.0, 17.44, 19.22, 24.80), "AVO": (0.63, 0.35, 18.96, 5.35, 12.73),
          "Attention PPO": (0.97, 0.27, 19.44, 8.19, 16.31), "DQN & IDM": (1.00, 0.36, 19.87, 7.55, 10.87),
          "Simplex-Drive": (0.95, 0.0, 19.36, 19.17, 21.32)},
    1.5: {"ORCA-Drive": (0.77, 0.0, 14.96, 10.62, 20.52), "AVO": (0.33, 0.72, 18.31, 4.74, 10.70),
          "Attention PPO": (0.92, 0.73, 19.44, 5.32, 12.35), "DQN & IDM": (1.00, 0.95, 19.73, 4.55, 8.87),
          "Simplex-Drive": (0.89, 0.0, 17.91, 10.22, 19.36)},
    2.0: {"ORCA-Drive": (0.56, 0.0, 15.27, 8.30, 14.09), "AVO": (0.30, 0.94, 17.66, 4.56, 8.70),
          "Attention PPO": (0.87, 0.83, 19.44, 5.32, 12.35), "DQN & IDM": (1.00, 1.00, 19.76, 3.95, 6.81),
          "Simplex-Drive": (0.85, 0.0, 17.80, 7.23, 15.78)},
}


def _controller(name: str, horizon: int) -> str:
    return f"{name}/k{horizon}" if name.startswith("simplex/") else name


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


def _run_job(job: tuple[str, float, int, int, str]) -> dict[str, Any]:
    from rta.evaluation import make_controller, run_episode

    controller, density, seed, max_steps, scenario = job
    name, horizon = controller, 4
    if controller.startswith("simplex/"):
        name, _, k = controller.rpartition("/k")
        horizon = int(k)
    try:
        ctrl = make_controller(name, horizon)
    except Exception as exc:  # a row that cannot be built is recorded, never dropped
        from rta.evaluation import EpisodeRecord

        rec = EpisodeRecord(controller=name, density=density, seed=seed, error=f"{type(exc).__name__}: {exc}")
    else:
        overrides = scenario_overrides(scenario, seed)
        rec = run_episode(ctrl, density, seed, max_steps=max_steps, env_overrides=overrides)
    d = rec.to_dict()  # keeps extra["decision_ms_all"]: the row's median and p99 need every decision
    d["controller_spec"] = controller
    d["scenario"] = scenario
    return d


def scenario_overrides(scenario: str, seed: int) -> dict[str, Any]:
    """``make_env`` overrides of a named scenario: ``table2`` (none) or ``blocked-lane``."""
    if scenario == "table2":
        return {}
    if scenario == "blocked-lane":
        return {"blocked_lane": True}
    raise InvalidInputError(f"scenario: expected 'table2' or 'blocked-lane', got {scenario!r}")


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
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    store = out / "episodes.jsonl"
    done = load_records(store)
    if store.exists() and store.stat().st_size and not store.read_bytes().endswith(b"\n"):
        # a write torn by an interruption: drop the partial line before appending
        text = store.read_text()
        store.write_text(text[: text.rfind("\n") + 1])
    # seed-major order: an interrupted campaign leaves every row and density with (nearly) the
    # same seeds done, so a partial table still compares rows on the same episodes
    jobs = []
    for s in range(episodes):
        for d in dens:
            for _, name in all_rows:
                c = _controller(name, horizon_periods)
                if _key(c, d, s) not in done:
                    jobs.append((c, d, s, max_steps, scenario))
    meta = {"episodes": episodes, "densities": dens, "horizon_periods": horizon_periods, "scenario": scenario,
            "rows": all_rows, "max_steps": max_steps}
    (out / "campaign.json").write_text(json.dumps(meta, indent=1) + "\n")
    bar = tqdm(total=len(jobs), desc=f"table1 ({len(done)} episodes already done)", unit="ep", disable=not progress)
    with store.open("a") as f:
        for _, rec in run_jobs(_run_job, jobs, workers=workers, backend=backend, ray_address=ray_address):
            f.write(json.dumps(rec) + "\n")
            f.flush()
            bar.update(1)
            bar.set_postfix_str(f"{rec['controller_spec']} d={rec['density']:g} s={rec['seed']}")
    bar.close()
    return write_report(out)


def _speed_ratios(report: dict[str, Any]) -> None:
    """Each row's speed ratio to ORCA-Drive alone at its density, on the seeds both ran:
    ``metrics["speed_ratio_to_orca"]`` (whole episodes) and ``["speed_first20_ratio_to_orca"]``."""
    orca = {r["density"]: {e["seed"]: e for e in r["per_episode"] if e.get("error") is None}
            for r in report["rows"] if r["controller"] == "orca-drive"}
    for r in report["rows"]:
        ref = orca.get(r["density"])
        if not ref:
            continue
        for key, out in (
            ("avg_speed_mps", "speed_ratio_to_orca"),
            ("speed_first20_mps", "speed_first20_ratio_to_orca"),
        ):
            pairs = [(e.get(key), ref[e["seed"]].get(key)) for e in r["per_episode"]
                     if e.get("error") is None and e["seed"] in ref]
            pairs = [(a, b) for a, b in pairs if a is not None and b is not None]
            if pairs:
                r["metrics"][out] = sum(a for a, _ in pairs) / sum(b for _, b in pairs)


def _fmt(v: Any, pct: bool = False) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "—"
    return f"{100 * v:.0f}%" if pct else f"{v:.2f}"


def write_report(out_dir: str | Path) -> dict[str, Any]:
    """``table1.json``, ``table1.md``, ``table1.csv`` and the plots, from ``episodes.jsonl``."""
    from rta.evaluation import aggregate, record_from_dict

    out = Path(out_dir)
    meta = json.loads((out / "campaign.json").read_text())
    recs = list(load_records(out / "episodes.jsonl").values())
    h = int(meta["horizon_periods"])
    report: dict[str, Any] = {"campaign": meta, "rows": []}
    for label, name in [tuple(r) for r in meta["rows"]]:
        c = _controller(name, h)
        for d in meta["densities"]:
            mine = sorted((r for r in recs if r["controller_spec"] == c and float(r["density"]) == float(d)
                           and int(r["seed"]) < int(meta["episodes"])), key=lambda r: r["seed"])
            built = [
                record_from_dict({k: v for k, v in r.items() if k not in ("controller_spec", "scenario")}) for r in mine
            ]
            m = aggregate(built) if built else {"episodes": 0}
            not_built = bool(mine) and all(
                (r.get("error") or "").startswith(("InvalidInputError: make_controller", "NotBuilt")) for r in mine
            )
            per = []
            for r in mine:
                r2 = dict(r)
                r2["extra"] = {k: v for k, v in r2.get("extra", {}).items() if k != "decision_ms_all"}
                per.append(r2)
            report["rows"].append({"row": label, "controller": c, "density": d, "metrics": m, "not_built": not_built,
                                   "paper": PAPER_TABLE1.get(float(d), {}).get(label), "per_episode": per})
    _speed_ratios(report)
    (out / "table1.json").write_text(json.dumps(report, indent=1) + "\n")
    _write_md(out, report)
    _write_csv(out, report)
    try:
        _plots(out, report)
    except Exception as exc:  # plots are a convenience; the tables are the result
        (out / "plots_error.txt").write_text(f"{type(exc).__name__}: {exc}\n")
    return report


_COLS = (("target_lane_rate", True), ("collision_rate", True), ("avg_speed_mps", False), ("min_distance_m", False),
         ("avg_min_distance_m", False))


def _viol(m: dict[str, Any]) -> str:
    """The premise column: — for rows run before the runtime premise check existed."""
    if m.get("assumption_violations") is None:
        return "—"
    return f"{m['assumption_violations']} [{_fmt(m.get('outside_guarantee_rate'), True)}]"


def _write_md(out: Path, report: dict[str, Any]) -> None:
    meta = report["campaign"]
    lines = [
        f"# Table I — {meta['episodes']} episodes per row and density, scenario {meta['scenario']}, "
        f"Simplex horizon k = {meta['horizon_periods']}",
        "",
        "Each cell: ours (the paper's). Distances centre-to-centre as the paper; the footprint gap, the "
        "ego-caused share of collisions, the mean speed of the other vehicles (the traffic's pace; — where the row "
        "was run before it was recorded), the BC active ratio, switches and decision times beside.",
        "",
    ]
    for d in meta["densities"]:
        lines += [
            f"## Density = {d:g} (vehicle/lane)",
            "",
            "| | Target Lane Rate | Collision Rate [ego-caused] | Avg_Speed (m/s) | Min_Dis (m) | Avg_Min_Dis (m) "
            "| Speed first 20 s (m/s) | Speed ratio to ORCA-Drive | Min gap (m) | Traffic speed (m/s) | BC active | "
            "Switches/ep "
            "| Decision ms median / p99 | Assumption violations [episodes outside the guarantee] | Episodes (failed) |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for row in report["rows"]:
            if row["density"] != d:
                continue
            m, p = row["metrics"], row["paper"]
            if row["not_built"]:
                paper = " / ".join(_fmt(p[i], pct) for i, (_, pct) in enumerate(_COLS)) if p else ""
                lines.append(f"| **{row['row']}** | not built ({paper} in the paper) | | | | | | | | | | | | | |")
                continue
            cells = []
            for i, (k, pct) in enumerate(_COLS):
                ours = _fmt(m.get(k), pct)
                if k == "collision_rate":
                    ours += f" [ego {_fmt(m.get('ego_caused_collision_rate'), True)}]"
                cells.append(f"{ours} ({_fmt(p[i], pct)})" if p else ours)
            dec = f"{_fmt(m.get('decision_ms_median'))} / {_fmt(m.get('decision_ms_p99'))}"
            lines.append(
                f"| **{row['row']}** | " + " | ".join(cells) + f" | {_fmt(m.get('speed_first20_mps'))} | "
                f"{_fmt(m.get('speed_ratio_to_orca'))} | {_fmt(m.get('min_gap_m'))} | "
                f"{_fmt(m.get('traffic_speed_mps'))} | {_fmt(m.get('bc_active_ratio'), True)} | "
                f"{_fmt(m.get('switches_per_episode'))} | {dec} | "
                f"{_viol(m)} | {m.get('episodes', 0)} ({m.get('failed_episodes', 0)}) |"
            )
        lines.append("")
    lines += _speed_accounting_md(report)
    (out / "table1.md").write_text("\n".join(lines) + "\n")


def _speed_accounting_md(report: dict[str, Any]) -> list[str]:
    """Where the speed goes, per monitor row: time and speed per source, the top switch
    reasons, the speed lost in the 2 s after a switch away from the AC."""
    rows = [r for r in report["rows"] if (r["metrics"].get("time_share_by_source") or {})]
    if not rows:
        return []
    out = [
        "## Where the speed goes (monitor rows)",
        "",
        "| Row | Density | Time [speed m/s] per source | Speed lost 2 s after a switch (m/s) | Top switch reasons "
        "(count) |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        m = r["metrics"]
        src = ", ".join(f"{k} {100 * v:.0f}% [{m['speed_by_source_mps'][k]:.1f}]"
                        for k, v in sorted(m["time_share_by_source"].items(), key=lambda kv: -kv[1]))
        why = "; ".join(f"{k} ({n})" for k, n in list((m.get("switch_reasons") or {}).items())[:3])
        out.append(f"| {r['row']} | {r['density']:g} | {src} | {_fmt(m.get('speed_lost_after_switch_mps'))} | {why} |")
    return out + [""]


def _write_csv(out: Path, report: dict[str, Any]) -> None:
    keys = ["target_lane_rate", "collision_rate", "ego_caused_collision_rate", "avg_speed_mps", "speed_first20_mps",
            "speed_ratio_to_orca", "speed_first20_ratio_to_orca", "traffic_speed_mps",
            "min_distance_m",
            "avg_min_distance_m", "min_gap_m", "avg_min_gap_m", "bc_active_ratio", "switches_per_episode",
            "decision_ms_median", "decision_ms_p99", "assumption_violations", "outside_guarantee_rate", "episodes",
            "failed_episodes"]
    with (out / "table1.csv").open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(
            [
                "row",
                "controller",
                "density",
                "not_built",
                *keys,
                "paper_target_lane_rate",
                "paper_collision_rate",
                "paper_avg_speed_mps",
                "paper_min_distance_m",
                "paper_avg_min_distance_m",
            ]
        )
        for row in report["rows"]:
            m, p = row["metrics"], row["paper"] or (None,) * 5
            w.writerow([row["row"], row["controller"], row["density"], row["not_built"], *[m.get(k) for k in keys], *p])


def _plots(out: Path, report: dict[str, Any]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    meta = report["campaign"]
    labels = [r[0] for r in meta["rows"]]
    dens = meta["densities"]
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    for ax, (key, title, pct) in zip(axes, (("target_lane_rate", "target lane rate", True),
                                            ("collision_rate", "collision rate", True),
                                            ("avg_speed_mps", "average speed (m/s)", False)), strict=True):
        w = 0.8 / max(len(labels), 1)
        for i, lab in enumerate(labels):
            vals = []
            for d in dens:
                row = next((r for r in report["rows"] if r["row"] == lab and r["density"] == d), None)
                v = row["metrics"].get(key) if row and not row["not_built"] else None
                vals.append(np.nan if v is None else (100 * v if pct else v))
            ax.bar(np.arange(len(dens)) + i * w, vals, w, label=lab)
        ax.set_xticks(np.arange(len(dens)) + 0.4 - w / 2, [f"density {d:g}" for d in dens])
        ax.set_title(title + (" (%)" if pct else ""))
        if pct:  # a rate axis from 0 (an all-zero row draws as no bar on a 0-100 axis, not around 0)
            ax.set_ylim(0.0, 105.0)
        if key == "avg_speed_mps":
            # the traffic's pace (mean speed of the other vehicles, over the rows that recorded it)
            line = None
            for j, d in enumerate(dens):
                tr = [
                    r["metrics"].get("traffic_speed_mps")
                    for r in report["rows"]
                    if r["density"] == d and not r["not_built"]
                ]
                tr = [t for t in tr if t is not None]
                if tr:
                    line = ax.hlines(
                        float(np.mean(tr)), j - w / 2, j + 0.8 - w / 2, colors="black", linestyles="dashed"
                    )
            if line is not None:
                ax.legend([line], ["traffic speed (mean of the other vehicles)"], loc="lower right", fontsize=7)
    handles, names = axes[0].get_legend_handles_labels()
    fig.legend(handles, names, loc="lower center", ncol=min(len(names), 5), fontsize=8)
    n_ep = meta.get("episodes")
    fig.suptitle(
        f"Table I on the Table II scenario: {n_ep if n_ep is not None else '?'} seeded episodes per row and density"
        f", {meta.get('max_steps', 200) * 0.5:.0f} s each",
        fontsize=10,
    )
    fig.tight_layout(rect=(0, 0.12, 1, 0.95))
    fig.savefig(out / "table1_bars.png", dpi=120)
    plt.close(fig)
    fig, axes = plt.subplots(1, len(dens), figsize=(5 * len(dens), 4.5), squeeze=False)
    for ax, d in zip(axes[0], dens, strict=True):
        data, names = [], []
        for lab in labels:
            row = next((r for r in report["rows"] if r["row"] == lab and r["density"] == d), None)
            gaps = [e["min_gap_m"] for e in (row["per_episode"] if row else []) if e.get("min_gap_m") is not None]
            if gaps:
                data.append(gaps)
                names.append(lab)
        if data:
            ax.boxplot(data)
            ax.set_xticks(range(1, len(names) + 1), names, rotation=30, ha="right", fontsize=7)
        ax.axhline(0.0, color="red", lw=0.8)
        ax.set_title(f"minimum footprint gap per episode, density {d:g}")
        ax.set_ylabel("m")
    fig.tight_layout()
    fig.savefig(out / "min_gap.png", dpi=120)
    plt.close(fig)
