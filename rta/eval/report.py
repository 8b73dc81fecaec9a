"""A campaign's report, from its ``campaign.json`` and ``episodes.jsonl``
(:func:`write_report`): ``table1.json`` (every row's metrics and per-episode records, and the
campaign's provenance), ``table1.md`` (the paper's layout, the paper's figures beside ours, the
provenance under the title), ``table1.csv`` (a row per Table I row and density, the commit and
configuration hash in its last columns) and PNG plots (:mod:`rta.eval.plots`).
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

from rta.eval.store import RECORD_EXTRAS, load_records, row_key

__all__ = ["write_report", "campaign_provenance", "provenance_line", "PAPER_TABLE1"]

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


def campaign_provenance(out: Path, meta: dict[str, Any], recs: list[dict[str, Any]]) -> dict[str, Any]:
    """The campaign's provenance: its stamps (``campaign.json``'s ``provenance``, one per
    invocation, and a ``provenance.json`` stamp added afterwards), the commits its episodes
    record (``unrecorded`` for episodes run before records carried one), and ``stamped``:
    whether any stamp exists."""
    runs = meta.get("provenance") or []
    runs = list(runs) if isinstance(runs, list) else [runs]
    extra = out / "provenance.json"
    if extra.exists():
        runs.append(json.loads(extra.read_text()))
    commits: dict[str, int] = {}
    for r in recs:
        c = r.get("commit") or "unrecorded"
        commits[c] = commits.get(c, 0) + 1
    return {"stamped": bool(runs), "runs": runs, "episode_commits": commits}


def provenance_line(prov: dict[str, Any]) -> str:
    """One line of Markdown saying where a campaign came from."""
    if not prov.get("stamped"):
        return ("**Provenance: none** — run before campaigns were stamped; the code that ran it is not recorded "
                "(at most the commit that added the folder).")
    parts = []
    for r in prov["runs"]:
        c = (r.get("commit") or "unknown")[:10]
        if r.get("added_afterwards"):
            parts.append(f"commit `{c}` (stamp added afterwards: {r.get('how_known', 'no source given')})")
        else:
            tree = "uncommitted changes in " + ", ".join(r["dirty_code"][:5]) if r.get("dirty_code") else (
                "tree clean" if r.get("dirty") is False else "tracked files outside the code changed")
            parts.append(f"commit `{c}` ({tree}), simplex-drive {r.get('version')}, {r.get('created_utc')}")
    hashes = sorted({r.get("config_hash") for r in prov["runs"] if r.get("config_hash")})
    commits = {c for c in prov.get("episode_commits", {}) if c != "unrecorded"}
    mixed = f" Episodes from {len(commits)} commits." if len(commits) > 1 else ""
    return f"Provenance: {'; '.join(parts)}; configuration hash {', '.join(hashes)}.{mixed}"


def write_report(out_dir: str | Path) -> dict[str, Any]:
    """``table1.json``, ``table1.md``, ``table1.csv`` and the plots, from ``episodes.jsonl``."""
    from rta.eval.episode import record_from_dict
    from rta.eval.metrics import aggregate

    out = Path(out_dir)
    meta = json.loads((out / "campaign.json").read_text())
    recs = list(load_records(out / "episodes.jsonl").values())
    h = int(meta["horizon_periods"])
    prov = campaign_provenance(out, meta, recs)
    report: dict[str, Any] = {"campaign": meta, "provenance": prov, "rows": []}
    for label, name in [tuple(r) for r in meta["rows"]]:
        c = row_key(name, h)[0]
        for d in meta["densities"]:
            mine = sorted((r for r in recs if r["controller_spec"] == c and float(r["density"]) == float(d)
                           and int(r["seed"]) < int(meta["episodes"])), key=lambda r: r["seed"])
            built = [record_from_dict({k: v for k, v in r.items() if k not in RECORD_EXTRAS}) for r in mine]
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
        from rta.eval.plots import plots

        plots(out, report)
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
        provenance_line(report.get("provenance") or {}),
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
                "commit",
                "dirty",
                "config_hash",
                "stamp_added_afterwards",
            ]
        )
        runs = (report.get("provenance") or {}).get("runs") or []
        last = runs[-1] if runs else {}
        for row in report["rows"]:
            m, p = row["metrics"], row["paper"] or (None,) * 5
            commits = sorted({e.get("commit") or "" for e in row["per_episode"]} - {""})
            dirty = sorted({str(e.get("dirty")) for e in row["per_episode"] if e.get("commit")})
            commit = ";".join(commits) or last.get("commit")
            w.writerow([row["row"], row["controller"], row["density"], row["not_built"], *[m.get(k) for k in keys], *p,
                        commit, ";".join(dirty) or last.get("dirty"), last.get("config_hash"),
                        last.get("added_afterwards")])
