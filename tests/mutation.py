"""Mutation check: plant each known bug in a copy of the project and run the suite on it.

    python -m tests.mutation [--json PATH] [--only NAME]

Each mutant must be *killed* (some test fails). The report lists every mutant, whether it was
killed, the first failing test and the time it took. The working tree is never modified: each
mutant runs in a temporary copy.
"""

from __future__ import annotations

import argparse
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

_NEVER_SILENT = "tests/rta/test_never_silent.py"

# (name, file, original text, mutated text, the tests to run)
MUTANTS: list[tuple[str, str, str, str, list[str]]] = [
    (
        "never silent: the prediction does not nest in the certificate in force",
        "rta/monitor.py",
        "        nest_predictions: bool = True,\n",
        "        nest_predictions: bool = False,\n",
        [_NEVER_SILENT + "::test_a_change_away_from_the_standing_ego_does_not_drop_the_ac"],
    ),
    (
        "never silent: the shield reports the decision's premises, not those of the world the step ends in",
        "rta/highway/shield.py",
        "        seen = self.monitor.observe(after)\n",
        "        seen = dec.assumption_violations\n",
        [_NEVER_SILENT + "::test_the_step_that_leaves_the_model_reports_it"],
    ),
    (
        "never silent: the prior keeps bounding a vehicle the check reports",
        "rta/spec/premises.py",
        "            if not (i in reported or (others[i].vehicle_id >= 0 and others[i].vehicle_id in excluded))]\n",
        "            if True]\n",
        ["tests/rta/test_premises.py::test_the_prior_bounds_only_vehicles_whose_premises_held"],
    ),
    (
        "never silent: the speed cap without the clip's overshoot",
        "rta/spec/assumptions.py",
        "    speed_max_mps: float = 40.0 + 6.0 * 0.1\n",
        "    speed_max_mps: float = 40.0\n",
        [_NEVER_SILENT + "::test_the_speed_premise_holds_at_highway_envs_speed_clip"],
    ),
    (
        "never silent: no flood detection",
        "rta/monitor.py",
        "        if sum(flood) > self.flood_reports:\n",
        "        if False:\n",
        [_NEVER_SILENT + "::test_a_flood_of_premise_reports_voids_the_guarantee_loudly"],
    ),
    (
        "Taylor-model sin/cos remainder dropped",
        "reach/sets/taylor.py",
        "_SERIES_REMAINDER_SCALE = 1.0\n",
        "_SERIES_REMAINDER_SCALE = 0.0\n",
        [
            "tests/reach/test_taylor.py::test_taylor_sets_contain_highway_env_trajectories",
            "tests/reach/test_taylor.py::test_arithmetic_encloses_the_functions",
        ],
    ),
    (
        "Taylor-model product truncation not bounded",
        "reach/sets/taylor.py",
        "        trunc = max(0.0, total_abs - kept_abs) + _MARGIN * total_abs\n",
        "        trunc = 0.0\n",
        ["tests/reach/test_taylor.py"],
    ),
    (
        "support bound: Hessian variation over the sub-box dropped",
        "reach/sets/taylor.py",
        "                extra = 0.5 * float(wf @ dH @ wf)\n",
        "                extra = 0.0\n",
        ["tests/reach/test_taylor.py"],
    ),
    (
        "support bound: concave-quadratic bound without its shift",
        "reach/sets/taylor.py",
        " + 0.5 * lam * float(wf @ wf)\n",
        "\n",
        ["tests/reach/test_taylor.py"],
    ),
    (
        "even power over an interval straddling 0 bounded away from 0",
        "reach/sets/taylor.py",
        "                plo = np.where((lower < 0) & (upper > 0), 0.0, plo)\n",
        "                pass\n",
        ["tests/reach/test_taylor.py"],
    ),
    (
        "next_mode never leaves AC",
        "rta/mode_manager.py",
        "    return TRANSITIONS[(mode, ok, bool(verdicts.in_phi_rec))]",
        "    return mode if mode is Mode.AC else TRANSITIONS[(mode, ok, bool(verdicts.in_phi_rec))]",
        ["tests/rta/test_simplex_properties.py", "tests/rta/test_monitor.py"],
    ),
    (
        "reach remainder term dropped",
        "reach/solve/substep.py",
        "_REMAINDER_SCALE = 1.0\n",
        "_REMAINDER_SCALE = 0.0\n",
        ["tests/reach/test_soundness.py::test_euler_sets_contain_highway_env_trajectories"],
    ),
    (
        "speed-clip correction across a limit 20 % short",
        "reach/solve/substep.py",
        "    rho = rho + 1e-12 * (1.0 + abs(m) + umax)\n",
        "    rho = 0.8 * rho\n",
        ["tests/reach/test_soundness.py::test_straddling_a_speed_limit_contains_highway_env"],
    ),
    (
        "compiled speed-clip correction across a limit 20 % short",
        "reach/solve/kernels.py",
        "    rho = best_rho + 1e-12 * (1.0 + abs(m) + umax)\n",
        "    rho = 0.8 * best_rho\n",
        ["tests/reach/test_kernels.py", "tests/reach/test_soundness.py::test_straddling_a_speed_limit_contains_highway_env"],
    ),
    (
        "compiled reach remainder term dropped",
        "reach/solve/kernels.py",
        "    if rem_scale != 1.0:\n        rx0, rx1 = rem_scale * rx0, rem_scale * rx1\n",
        "    if True:\n        rx0, rx1 = 0.0 * rx0, 0.0 * rx1\n",
        ["tests/reach/test_kernels.py", "tests/reach/test_soundness.py::test_euler_sets_contain_highway_env_trajectories"],
    ),
    (
        "progress rule's creep applied unchecked",
        "rta/progress.py",
        '            got = mon.filtered(p, (mon.creep_accel_mps2, steer), name="creep")\n',
        "            got = (mon.creep_accel_mps2, steer)\n",
        ["tests/rta/test_filter_mode.py"],
    ),
    (
        "progress rule: the blocked-lane trigger never fires",
        "rta/progress.py",
        "        return plan if plan != lane else None\n",
        "        return None\n",
        ["tests/rta/test_filter_mode.py"],
    ),
    (
        "progress rule: no creep in BC behind a block",
        "rta/progress.py",
        "            creep = self._creep(mon, p) if blocked is not None else None\n",
        "            creep = None\n",
        ["tests/rta/test_filter_mode.py"],
    ),
    (
        "creep heads back into a blocked lane",
        "rta/progress.py",
        '                 if 0 <= k < road.lanes and not self._standing_ahead(mon, p.world, k)\n                 and (k != lane or abs(ego.y_m - road.lane_center(k)) > 0.5)]\n',
        '                 if 0 <= k < road.lanes and k != lane]\n',
        ["tests/rta/test_filter_mode.py"],
    ),
    (
        "progress rule does not filter ORCA-Drive's command",
        "rta/progress.py",
        "        if bc_ok is False and bc_fault is None and not mon.bc_filter:\n",
        "        if False:\n",
        ["tests/rta/test_filter_mode.py"],
    ),
    (
        "spec clearance ignored",
        "rta/spec/safety.py",
        '                    if gap < self.clearance_m:\n                        first = Violation(j, float(times[j]), '
        'i, "clearance"',
        '                    if gap < 0.0:\n                        first = Violation(j, float(times[j]), i, '
        '"clearance"',
        ["tests/rta/test_spec.py", "tests/rta/test_simplex_properties.py"],
    ),
    (
        "vehicles behind the ego ignored",
        "rta/controllers/orca_drive.py",
        "            if abs(p[0]) > c.range_m:\n                continue",
        "            if abs(p[0]) > c.range_m or p[0] < 0:\n                continue",
        ["tests/rta/test_orca_drive.py"],
    ),
    (
        "first period evaluated with a zero command",
        "rta/certify.py",
        '            if period == 0 and first is not None:\n                return Interval([first[0], first[1]], [first[0], first[1]])',
        '            if period == 0 and first is not None:\n                return Interval([0.0, 0.0], [0.0, 0.0])',
        ["tests/rta/test_monitor.py"],
    ),
    (
        "k = 1: recovery's first period with a zero command",
        "rta/certify.py",
        "            inputs: Any = law(U0)  # a reach.solve.laws schedule",
        "            inputs: Any = law(None if U0 is None else Interval([0.0, 0.0], [0.0, 0.0]))  # a reach.solve.laws schedule",
        ["tests/rta/test_monitor.py", "tests/rta/test_simplex_properties.py"],
    ),
    (
        "deept: softmax linear term dropped",
        "rta/learning/bounds_deept.py",
        "        w_c, w_G = _with_fresh(w0, J @ s_G, w_rem, syms)",
        "        w_c, w_G = _with_fresh(w0, 0.0 * (J @ s_G), w_rem, syms)",
        ["tests/rta/test_attention_ppo.py"],
    ),
    (
        "ORCA-Drive stopping line: this period's travel not charged",
        "rta/controllers/orca_drive.py",
        "        rest = room - max(ego.speed_mps, 0.0) * (rho + h) / 2\n",
        "        rest = room\n",
        ["tests/rta/test_orca_drive.py"],
    ),
    (
        "footprint premise: a change toward the ego's lane excused",
        "rta/spec/premises.py",
        "    if not _may_enter(world, i, k, spec, expected, -1, j, scene):\n        sides.append(olo[1] - cy.min())\n",
        "    if False:\n        sides.append(olo[1] - cy.min())\n",
        ["tests/rta/test_premises.py"],
    ),
    (
        "crashed vehicle pushed back: touching 10 % short",
        "rta/spec/prediction.py",
        "                touch = 0.5 * (lengths[i] + lengths[ahead].max())\n",
        "                touch = 0.45 * (lengths[i] + lengths[ahead].max())\n",
        ["tests/rta/test_conformance.py::test_a_crashed_vehicle_pushed_back_by_a_reversing_leader"],
    ),
    (
        "theorem1: a solver timeout counted as a countermodel",
        "proofs/theorem1.py",
        '    if r.status == "sat":\n        return Result(yes, True, r.detail, "sat")',
        '    if r.status != "unsat":\n        return Result(yes, True, r.detail, "sat")',
        ["tests/proofs/test_theorem1.py"],
    ),
    # (the law is written once, in rta.certify; the property tests' trace checker shares it with the
    # monitor, so it no longer catches this mutant: the unit tests of the law do)
    (
        "k periods: the AC's first command held for every period (its command set discarded)",
        "rta/certify.py",
        '            return ac.input_set(S, wsk) if hasattr(ac, "input_set") else ac.command_set(wsk)\n',
        '            ac.command_set(wsk)\n            return Interval([first[0], first[1]], [first[0], first[1]]) if first is not None else ac.command_set(wsk)\n',
        ["tests/rta/test_monitor.py", "tests/rta/test_certify.py::test_the_ac_horizon_input_law"],
    ),
    (
        "next_mode never leaves AC (disturbance property test)",
        "rta/mode_manager.py",
        "    return TRANSITIONS[(mode, ok, bool(verdicts.in_phi_rec))]",
        "    return mode if mode is Mode.AC else TRANSITIONS[(mode, ok, bool(verdicts.in_phi_rec))]",
        ["tests/rta/test_simplex_properties.py::test_no_ego_caused_collision_under_disturbances"],
    ),
    (
        "next_mode never leaves AC (drawn-traffic property test)",
        "rta/mode_manager.py",
        "    return TRANSITIONS[(mode, ok, bool(verdicts.in_phi_rec))]",
        "    return mode if mode is Mode.AC else TRANSITIONS[(mode, ok, bool(verdicts.in_phi_rec))]",
        ["tests/rta/test_simplex_properties.py::test_invariant_on_drawn_traffic_scenarios"],
    ),
    (
        "CROWN: Tanh/Sigmoid line offsets without the stationary points",
        "rta/learning/crown.py",
        "        cand = [l, u] + [np.where((x >= l) & (x <= u), x, l) for x in _stationary(kind, k)]\n",
        "        cand = [l, u]\n",
        ["tests/rta/test_crown.py"],
    ),
    (
        "closed-loop input through a network: CROWN's gap dropped",
        "rta/learning/crown.py",
        "    own = 0.5 * np.maximum(gap, 0.0) + PAD * (1.0 + np.abs(centre) + np.abs(shared).sum(axis=1))\n",
        "    own = 0.0 * gap + 1e-12\n",
        ["tests/rta/test_crown.py"],
    ),
    (
        "MLP observation: the leader counted only when certainly ahead",
        "rta/learning/mlp_policy.py",
        "            maybe = bool(lanes & ego_lanes) and bhi[0] > elo[0]\n",
        "            maybe = bool(lanes & ego_lanes) and bhi[0] > elo[0] and len(lanes) > 99\n",
        ["tests/rta/test_mlp_policy.py"],
    ),
    (
        "lane-change heading bound 0.5 rad",
        "rta/spec/assumptions.py",
        "    lane_change_heading_max_rad: float = math.pi / 4\n",
        "    lane_change_heading_max_rad: float = 0.5\n",
        ["tests/rta/test_spec.py"],
    ),
    (
        "blind lanes ignored",
        "rta/spec/safety.py",
        "        pred = self.predict(world_set, A, np.asarray(times, dtype=float), blind, front, context)",
        "        pred = self.predict(world_set, A, np.asarray(times, dtype=float), frozenset(), front, context)",
        ["tests/rta/test_spec.py"],
    ),
    # the conformance premises (tests/rta/test_conformance.py), each bound tightened by 10 %
    (
        "premise: reverse speed bound 10 % tighter",
        "rta/spec/assumptions.py",
        "    reverse_speed_max_mps: float = 3.6\n",
        "    reverse_speed_max_mps: float = 3.24\n",
        ["tests/rta/test_conformance.py::test_reversing_queues_stay_in_the_prediction"],
    ),
    (
        "premise: chain gap 10 % tighter",
        "rta/spec/assumptions.py",
        "    chain_gap_max_m: float = 12.5\n",
        "    chain_gap_max_m: float = 11.25\n",
        ["tests/rta/test_conformance.py::test_idm_reversal_speed_and_chain_gap"],
    ),
    (
        "premise: slip bound 10 % tighter",
        "rta/spec/assumptions.py",
        "    slip_max_rad: float = math.atan(math.tan(math.pi / 3) / 2)\n",
        "    slip_max_rad: float = 0.9 * math.atan(math.tan(math.pi / 3) / 2)\n",
        ["tests/rta/test_conformance.py::test_motion_direction_bound_holds_for_lane_changes"],
    ),
    (
        "premise: crashed vehicle's travel 10 % shorter",
        "reach/occupancy.py",
        "        fwd = max(v_hi, 0.0) * np.minimum(t, 1.0)\n",
        "        fwd = 0.9 * max(v_hi, 0.0) * np.minimum(t, 1.0)\n",
        ["tests/rta/test_conformance.py::test_crashed_vehicles_stay_in_the_prediction"],
    ),
    (
        "premise: a change's steering offset 10 % smaller",
        "rta/spec/assumptions.py",
        "(\n            1.5 * lane_width_m if changing_lanes else lane_width_m + self.lane_tolerance_m\n        )",
        "(\n            1.35 * lane_width_m if changing_lanes else 0.9 * (lane_width_m + self.lane_tolerance_m)"
        "\n        )",
        ["tests/rta/test_conformance.py::test_steering_offset_premise"],
    ),
    (
        "premise: the band drops the lane a change came from",
        "rta/spec/prediction.py",
        "            lanes.add(road.lane_of(c + math.copysign(road.lane_width_m, off)))\n",
        "                pass\n",
        ["tests/rta/test_conformance.py::test_lane_changes_stay_in_the_prediction"],
    ),
    (
        "runtime premise check: the band never reported",
        "rta/spec/premises.py",
        "    if float(p.times_s[j]) <= expected.period_s + 1e-6 and "
        "not any(a - _TOL <= o.y_m <= b + _TOL for a, b in ivals):\n",
        "    if False:\n",
        ["tests/rta/test_premises.py"],
    ),
    (
        "the ego may reverse (braking not limited to the stop)",
        "rta/certify.py",
        "        return (max(cmd[0], a_floor), cmd[1]) if cmd[0] < a_floor else cmd\n",
        "        return cmd\n",
        ["tests/rta/test_conformance.py::test_the_ego_never_reverses_under_the_shield"],
    ),
    (
        "no chain bound (IDM never reverses, nobody runs into the vehicle ahead)",
        "rta/spec/prediction.py",
        "            if alt is not None:\n                c_lo[i, :, 0] = np.minimum(c_lo[i, :, 0], alt)\n",
        "            if False:\n                c_lo[i, :, 0] = np.minimum(c_lo[i, :, 0], alt)\n",
        [
            "tests/rta/test_conformance.py::test_reversing_leader_is_avoided",
            "tests/rta/test_conformance.py::test_reversing_queues_stay_in_the_prediction",
        ],
    ),
    (
        "standing tail: the lateral range read at the stop only",
        "rta/spec/safety.py",
        "            lo = np.array([x_inf, min(pred.occ_lo[i, -1, 1], far[0][i, 1])])\n"
        "            hi = np.array([x_inf + 1e6, max(pred.occ_hi[i, -1, 1], far[1][i, 1])])\n",
        "            lo = np.array([x_inf, pred.occ_lo[i, -1, 1]])\n            hi = np.array([x_inf + 1e6, "
        "pred.occ_hi[i, -1, 1]])\n",
        ["tests/proofs/test_stopped.py"],
    ),
    (
        "standing tail: a crashed vehicle's roll-back after the stop ignored",
        "rta/spec/safety.py",
        "            x_inf = min(pred.occ_lo[i, -1, 0], far[0][i, 0])",
        "            x_inf = pred.occ_lo[i, -1, 0]",
        ["tests/proofs/test_stopped.py"],
    ),
    (
        "PO4: the landing set not required to be certified",
        "proofs/po4_ac_horizon.py",
        "    if v.ok and stopped:\n",
        "    if (v.ok and stopped) or v.violation is None or v.violation.step > m:\n",
        ["tests/proofs/test_cells.py::test_po4_needs_the_landing_set_certified"],
    ),
    (
        "theorem1: the monitor's base case without R(s0, BK, inf) checked",
        "proofs/theorem1.py",
        "    base_premise = z3.And(Safe(s0), Cert(s0)) if base_cert else Safe(s0)\n",
        "    base_premise = Safe(s0)\n",
        ["tests/proofs/test_theorem1.py"],
    ),
    (
        "responsibility: a cut-in judged without the follower's RSS gap (R3)",
        "rta/eval/responsibility.py",
        "        if gap < spec.follower_gap_required_m(f.speed_mps, w.ego.speed_mps):\n",
        "        if gap < 0.0:\n",
        ["tests/rta/test_responsibility.py"],
    ),
    # every way the monitor chooses a command, each mutant killed by the property suite alone
    # (tests/rta/test_simplex_properties.py: the trace checker's per-decision recheck)
    (
        "modes: filter mode skips its bisection, the AC's proposal applied when the lowest acceleration is "
        "recoverable",
        "rta/certify.py",
        "        best, best_fp, best_v, hi = lo, fp, v, a_prop\n",
        "        return proposal, fp, v\n",
        ["tests/rta/test_simplex_properties.py::test_invariant_in_every_monitor_configuration"],
    ),
    (
        "modes: filter mode applies the AC's proposal unlowered (its filtered command discarded)",
        "rta/intervention.py",
        "        filtered = mon.filtered(p, cmd_ac)\n",
        "        filtered = cmd_ac if mon.filtered(p, cmd_ac) is not None else None\n",
        ["tests/rta/test_simplex_properties.py::test_invariant_in_every_monitor_configuration"],
    ),
    (
        "modes: bc_filter applies ORCA-Drive's command unlowered as orca-filtered",
        "rta/monitor.py",
        '            low = self.filtered(p, cmd, "bc_filtered")\n',
        '            low = cmd if self.filtered(p, cmd, "bc_filtered") is not None else None\n',
        ["tests/rta/test_simplex_properties.py::test_invariant_in_every_monitor_configuration"],
    ),
    (
        "modes: k >= 2, the AC's k-period horizon verdict ignored",
        "rta/ac_check.py",
        "    if not vh.ok:\n        return False, f\"R(s, AC, {mon.k}\u0394t) leaves phi_safe",
        "    if False:\n        return False, f\"R(s, AC, {mon.k}\u0394t) leaves phi_safe",
        ["tests/rta/test_simplex_properties.py::test_invariant_in_every_monitor_configuration"],
    ),
    (
        "modes: the progress rule's creep applied unchecked (property test)",
        "rta/progress.py",
        '            got = mon.filtered(p, (mon.creep_accel_mps2, steer), name="creep")\n',
        "            got = (mon.creep_accel_mps2, steer)\n",
        ["tests/rta/test_simplex_properties.py::test_invariant_behind_a_blocked_lane_with_the_progress_rule"],
    ),
]


def run_mutant(name: str, rel: str, old: str, new: str, tests: list[str]) -> dict:
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="sd-mutant-") as tmp:
        dst = Path(tmp) / "repo"
        shutil.copytree(
            ROOT,
            dst,
            ignore=shutil.ignore_patterns(".git", ".venv", "checkpoints", "out", "__pycache__", ".hypothesis"),
        )
        f = dst / rel
        src = f.read_text()
        if old not in src:
            return {"mutant": name, "killed": False, "error": f"pattern not found in {rel}", "seconds": 0.0}
        f.write_text(src.replace(old, new, 1))
        r = subprocess.run([sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *tests],
                           cwd=dst, capture_output=True, text=True)
        failed = [ln.split(" ")[1] for ln in r.stdout.splitlines() if ln.startswith("FAILED")]
        return {"mutant": name, "file": rel, "killed": r.returncode != 0, "killed_by": failed[0] if failed else None,
                "summary": (r.stdout.strip().splitlines() or [""])[-1], "seconds": round(time.perf_counter() - t0, 1)}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None)
    ap.add_argument("--only", default=None, help="run the mutants whose name contains this")
    args = ap.parse_args(argv)
    report = []
    for m in MUTANTS:
        if args.only and args.only not in m[0]:
            continue
        res = run_mutant(*m)
        report.append(res)
        print(
            f"{'KILLED  ' if res['killed'] else 'SURVIVED'} {res['mutant']:<45} by {res.get('killed_by')}  "
            f"({res['seconds']} s)",
            flush=True,
        )
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=1) + "\n")
    return 0 if all(r["killed"] for r in report) else 1


if __name__ == "__main__":
    raise SystemExit(main())
