"""Table I's metrics: per episode of the monitor, where the speed goes
(:func:`speed_accounting`), and over episodes (:func:`aggregate`): rates over episodes and the
means over episodes of the per-episode figures (the paper averages its 50 runs). No episode
is dropped: one that raised is recorded with its error and counted as failed in every rate.

The switch reasons are counted by the decision's reason as data (``Decision.why.label``:
the check that decided and the violation's kind, :class:`rta.decision.Reason`);
:func:`reason_class` reads an English ``reason`` into a class of its own, for records that
have only the text. The sources, the progress rule and the premise reports are read from the
decision's fields.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rta.eval.record import EpisodeRecord

__all__ = ["reason_class", "speed_accounting", "aggregate"]


def reason_class(reason: str) -> str:
    """A decision's reason without its figures: the failed check and the kind of violation
    (``"R(s, AC, 1Δt) leaves phi_safe: clearance"``), for counting."""
    text = reason.split("): ", 1)[1] if reason.startswith("BC (") and "): " in reason else reason
    text = text.split("; ")[0]
    head, _, rest = text.partition(": ")
    if head == "progress rule":
        return head
    words = rest.split()
    return f"{head}: {words[0]}" if words and words[0].isalpha() else head


def speed_accounting(sources: list[str], reasons: list[str], speed_at_decision: list[float],
                     speed_after: list[float], lookahead: int = 4, *, labels: bool = False) -> dict[str, Any]:
    """Where the speed goes in one episode of the monitor: steps and mean speed (over the
    period each decision started) per source, the reasons of the switches away from the AC by
    count, and the speed lost in the ``lookahead`` periods (2 s) after each such switch.
    ``labels``: ``reasons`` are already classes (``Decision.why.label``), else English reasons
    (:func:`reason_class`)."""
    by: dict[str, dict[str, float]] = {}
    for src, v in zip(sources, speed_at_decision, strict=False):
        e = by.setdefault(src, {"steps": 0, "speed_sum": 0.0})
        e["steps"] += 1
        e["speed_sum"] += v
    by_source = {k: {"steps": int(e["steps"]), "mean_speed_mps": e["speed_sum"] / e["steps"]} for k, e in by.items()}
    counts: dict[str, int] = {}
    lost: list[float] = []
    ac = ("ac", "ac-filtered")
    for i in range(1, len(sources)):
        if sources[i - 1] in ac and sources[i] not in ac:
            c = reasons[i] if labels else reason_class(reasons[i])
            counts[c] = counts.get(c, 0) + 1
            j = i + lookahead - 1  # speed_after[j]: the speed lookahead periods after decision i
            if j < len(speed_after):
                lost.append(speed_at_decision[i] - speed_after[j])
    return {"by_source": by_source, "switch_reasons": dict(sorted(counts.items(), key=lambda kv: -kv[1])),
            "speed_lost_after_switch_mps": float(np.mean(lost)) if lost else None, "switches_away_from_ac": len(lost)}


def aggregate(records: list[EpisodeRecord]) -> dict[str, Any]:
    """Table I's metrics over episodes (failed episodes count as failures in the rates)."""
    n = len(records)
    if n == 0:
        return {"episodes": 0}
    ok = [r for r in records if r.error is None]

    def mean(attr: str) -> float | None:
        vals = [getattr(r, attr) for r in ok if getattr(r, attr) is not None and math.isfinite(getattr(r, attr))]
        return float(np.mean(vals)) if vals else None

    all_ms = [x for r in ok for x in r.extra.get("decision_ms_all", [])]
    out: dict[str, Any] = {
        "episodes": n,
        "failed_episodes": n - len(ok),
        "target_lane_rate": sum(r.reached_target_lane for r in ok) / n,
        "collision_rate": sum(r.collided for r in ok) / n,
        "ego_caused_collision_rate": sum(r.collided and r.ego_caused for r in ok) / n,
        "avg_speed_mps": mean("avg_speed_mps"),
        "speed_first20_mps": mean("speed_first20_mps"),
        "traffic_speed_mps": mean("traffic_speed_mps"),
        "min_distance_m": mean("min_distance_m"),
        "avg_min_distance_m": mean("avg_min_distance_m"),
        "min_gap_m": mean("min_gap_m"),
        "avg_min_gap_m": mean("avg_min_gap_m"),
        "decision_ms_median": float(np.median(all_ms)) if all_ms else None,
        "decision_ms_p99": float(np.percentile(all_ms, 99)) if all_ms else None,
        "env_step_ms_median": mean("env_step_ms_median"),
        "fallback_step_share": (sum(r.fallback_steps for r in ok) / max(sum(r.steps for r in ok), 1)),
        "assumption_violations": (None if any(r.assumption_violations is None for r in ok)
                                  else int(sum(r.assumption_violations or 0 for r in ok))),
        "outside_guarantee_rate": (None if any(r.outside_guarantee is None for r in ok)
                                   else sum(bool(r.outside_guarantee) for r in ok) / n),
        "initial_state_outside": int(sum(not r.initial_state_ok for r in ok)),
    }
    srcs: dict[str, list[float]] = {}
    steps_total = 0
    for r in ok:
        for k, e in (r.extra.get("by_source") or {}).items():
            srcs.setdefault(k, []).append(e["steps"])
            srcs.setdefault(k + "|speed", []).append(e["mean_speed_mps"] * e["steps"])
        steps_total += sum(e["steps"] for e in (r.extra.get("by_source") or {}).values())
    if steps_total:
        out["time_share_by_source"] = {k: sum(v) / steps_total for k, v in srcs.items() if "|" not in k}
        out["speed_by_source_mps"] = {k: sum(srcs[k + "|speed"]) / sum(v) for k, v in srcs.items() if "|" not in k}
        reasons: dict[str, int] = {}
        for r in ok:
            for k, c in (r.extra.get("switch_reasons") or {}).items():
                reasons[k] = reasons.get(k, 0) + int(c)
        out["switch_reasons"] = dict(sorted(reasons.items(), key=lambda kv: -kv[1])[:8])
        lost = [
            r.extra["speed_lost_after_switch_mps"] for r in ok if r.extra.get("speed_lost_after_switch_mps") is not None
        ]
        out["speed_lost_after_switch_mps"] = float(np.mean(lost)) if lost else None
    sw = [r.switches for r in ok if r.switches is not None]
    bc = [r.bc_active_ratio for r in ok if r.bc_active_ratio is not None]
    if sw:
        out["switches_per_episode"] = float(np.mean(sw))
    if bc:
        out["bc_active_ratio"] = float(np.mean(bc))
    return out
