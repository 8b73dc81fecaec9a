"""The ``simplex-drive`` command line.

Sub-commands dispatch lazily to each package, so importing this module imports none of
them. Available now:

* ``simplex-drive reach-demo [--out DIR] [--periods K] [--samples N]``: a flowpipe of the
  highway-env bicycle with sampled trajectories of highway-env's own vehicle drawn over it
  (PNG + JSON), and the escape count (zero for a sound set).
* ``simplex-drive evaluate --controller NAME --density D --episodes N --seed S [--json PATH]
  [--workers W]``: seeded episodes (seeds S, S+1, ...) of the Table II scenario; prints the
  metrics and writes them with every episode's record.
* ``simplex-drive table1 [--episodes 50] [--densities 1,1.5,2] [--workers N] [--backend local|ray]
  [--horizon K] [--scenario table2|blocked-lane] [--out DIR]``: every Table I row on the same
  seeds, per-episode results (resumable), ``table1.{json,md,csv}`` and plots (``rta.eval``).

Every ``--controller`` / ``--advanced`` / ``--rows`` name is read by one registry
(:func:`rta.registry.parse`).
* ``simplex-drive render --controller simplex --seed S --out FILE.gif``: one episode's frames
  (highway-env, offscreen) with the mode and the ego's reachable sets overlaid (``rta.render``).
* ``simplex-drive verify --controller C --obligation PO1..PO4|all [--region FILE] --out DIR``:
  the proof obligations over cells, a report with maps and replayable counterexamples.
* ``simplex-drive recoverable-region [--region FILE] --out DIR``: phi_rec over grids of
  relative states with the simulated ground truth beside it (PNG heat maps + JSON).
* ``simplex-drive snapshot --scenario blocked-lane --seed S --step K --out FILE.png``: the
  paper's Fig. 5 view of one step (vehicles, reachable sets, ORCA half-planes).
* ``simplex-drive report [--campaigns DIR,...] [--out docs/results.md]``: the results page
  regenerated from campaign folders, each labelled with its provenance (``rta.eval.results``).
* ``simplex-drive replay TRACE``: re-run a trace (``rta.trace.Trace`` JSON, from a file or
  inline) in highway-env in its role (behind the monitor, guarded by the backup, or alone),
  print every decision and the verdicts.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path


def _reach_demo(args: argparse.Namespace) -> int:
    import math

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from reach import BicycleParams, Interval, reach_bicycle, simulate_bicycle
    from reach.plotting import plot_flowpipe_xy

    params = BicycleParams.table2()
    init = Interval.from_center_radius([0.0, 0.0, 0.0, 20.0], [0.5, 0.2, 0.02, 0.5])
    u = Interval([-2.0, -0.05], [2.0, 0.05])
    fp = reach_bicycle(init, u, args.periods, params=params)
    rng = np.random.default_rng(args.seed)
    trajs = []
    corners = u.vertices()
    for i in range(args.samples):
        x0 = init.vertices()[i % 16] if i < 16 * 4 else rng.uniform(init.lower, init.upper)
        U = corners[rng.integers(4, size=args.periods)]
        trajs.append(simulate_bicycle(x0, U, params=params))
    T = np.array(trajs)
    escapes = sum(int((~fp.step_sets[j].contains_points(T[:, j])).sum()) for j in range(T.shape[1]))
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(9, 4))
    plot_flowpipe_xy(ax, fp, T)
    ax.set_title(
        f"reach_bicycle: {args.periods} periods x {fp.substeps} sub-steps, {len(T)} sampled runs, {escapes} escapes"
    )
    fig.tight_layout()
    fig.savefig(out / "flowpipe_xy.png", dpi=130)
    summary = {
        "periods": args.periods,
        "substeps": fp.substeps,
        "samples": len(T),
        "escapes": escapes,
        "final_interval_hull": {
            "lower": fp.final_set.interval_hull().lower.tolist(),
            "upper": fp.final_set.interval_hull().upper.tolist(),
        },
        "steering_max_rad": params.steering_max_rad,
        "pi_over_6": math.pi / 6,
    }
    (out / "flowpipe.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))
    print(f"wrote {out / 'flowpipe_xy.png'}")
    return 0 if escapes == 0 else 1


def _controller_name(args: argparse.Namespace) -> str:
    """``--controller`` as a registry name: ``simplex`` is the monitor with ``--advanced``."""
    return f"simplex/{args.advanced}" if args.controller == "simplex" else args.controller


def _evaluate(args: argparse.Namespace) -> int:
    from reach.errors import SimplexDriveError
    from rta.eval.campaign import evaluate
    from rta.highway.scenarios import SCENARIOS
    from rta.registry import build, parse

    name = _controller_name(args)
    if args.intervention is not None and not name.startswith("simplex/"):
        print("simplex-drive evaluate: --intervention applies to --controller simplex", file=sys.stderr)
        return 2
    bad = _bad_options(
        args,
        episodes=(1, "an integer >= 1"),
        density=(0.0, "a number > 0"),
        max_steps=(1, "an integer >= 1"),
        workers=(1, "an integer >= 1"),
        horizon=(1, "an integer >= 1"),
    )
    if bad:
        print(f"simplex-drive evaluate: {bad}", file=sys.stderr)
        return 2
    if args.scenario not in SCENARIOS:
        print(f"simplex-drive evaluate: expected --scenario one of {list(SCENARIOS)}, got {args.scenario!r}",
              file=sys.stderr)
        return 2
    if args.intervention not in (None, "switch", "filter"):
        print(
            f"simplex-drive evaluate: expected --intervention switch or filter, got {args.intervention!r}",
            file=sys.stderr,
        )
        return 2
    try:  # one registry: a bad name or module:attr is a one-line error
        build(parse(name, "--controller", horizon_periods=args.horizon, intervention=args.intervention),
              "--controller")
    except SimplexDriveError as exc:
        print(f"simplex-drive evaluate: {exc}", file=sys.stderr)
        return 2
    out = evaluate(name, args.density, args.episodes, args.seed, workers=args.workers, max_steps=args.max_steps,
                   horizon_periods=args.horizon, scenario=args.scenario, intervention=args.intervention)
    m = out["metrics"]
    print(json.dumps({"controller": name, "density": args.density, "metrics": m}, indent=2))
    rows = [
        ("target lane rate", m.get("target_lane_rate"), "{:.0%}"),
        ("collision rate", m.get("collision_rate"), "{:.0%}"),
        ("  caused by the ego", m.get("ego_caused_collision_rate"), "{:.0%}"),
        ("avg speed (m/s)", m.get("avg_speed_mps"), "{:.2f}"),
        ("speed, first 20 s (m/s)", m.get("speed_first20_mps"), "{:.2f}"),
        ("min distance (m)", m.get("min_distance_m"), "{:.2f}"),
        ("avg min distance (m)", m.get("avg_min_distance_m"), "{:.2f}"),
        ("BC active ratio", m.get("bc_active_ratio"), "{:.0%}"),
        ("switches / episode", m.get("switches_per_episode"), "{:.1f}"),
        ("decision ms median / p99", (m.get("decision_ms_median"), m.get("decision_ms_p99")), None),
        ("speed lost 2 s after a switch", m.get("speed_lost_after_switch_mps"), "{:.2f}"),
        ("assumption violations", m.get("assumption_violations"), "{}"),
        ("  episodes outside guarantee", m.get("outside_guarantee_rate"), "{:.0%}"),
    ]
    label = (
        name
        + (f"+{args.intervention}" if args.intervention else "")
        + ("" if args.scenario == "table2" else f" ({args.scenario})")
    )
    print(
        f"\n{label}, density {args.density}, {m.get('episodes')} episodes (seeds "
        f"{args.seed}..{args.seed + args.episodes - 1})"
    )
    for label, val, fmt in rows:
        if val is None:
            continue
        if isinstance(val, tuple):
            if None in val:
                continue
            text = f"{val[0]:.2f} / {val[1]:.2f}"
        else:
            text = (fmt or "{}").format(val)
        print(f"  {label:<26} {text}")
    for src, share in (m.get("time_share_by_source") or {}).items():
        print(f"  time {src:<21} {share:.0%} at {m['speed_by_source_mps'][src]:.2f} m/s")
    for why, n in list((m.get("switch_reasons") or {}).items())[:3]:
        print(f"  switch: {n:>4} x {why}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
        print(f"wrote {args.json}")
    return 0 if m.get("failed_episodes", 0) == 0 else 1


def _train(args: argparse.Namespace) -> int:
    if args.algo not in ("ppo", "dqn-idm"):
        print(f"simplex-drive train: unknown algorithm {args.algo!r}; expected 'ppo' or 'dqn-idm'", file=sys.stderr)
        return 2
    if args.algo == "dqn-idm":
        from rta.learning.dqn_idm import train_dqn_idm

        meta = train_dqn_idm(
            args.timesteps, args.seed, args.out, resume=args.resume, checkpoint_every=args.checkpoint_every
        )
        print(
            json.dumps(
                {"timesteps": meta["timesteps"], "wall_s": meta["wall_s"], "last": (meta["curve"] or [{}])[-1]},
                indent=2,
            )
        )
        return 0
    from rta.learning.train import train_ppo

    meta = train_ppo(
        args.timesteps,
        args.seed,
        args.out,
        resume=args.resume,
        n_envs=args.envs,
        checkpoint_every=args.checkpoint_every,
        init_from=args.init_from,
        speed_scale_mps=args.speed_scale,
        start_speed_prob=args.start_speed_prob,
        alive_bonus=args.alive_bonus,
        shielded=args.shielded,
        intervention_penalty=args.intervention_penalty,
        lane_penalty=args.lane_penalty,
    )
    last = meta["curve"][-1] if meta["curve"] else {}
    print(json.dumps({"timesteps": meta["timesteps"], "wall_s": meta["wall_s"], "last": last}, indent=2))
    return 0


def _prove(args: argparse.Namespace) -> int:
    if args.theorem != "theorem1":
        print(f"simplex-drive prove: unknown theorem {args.theorem!r}; expected 'theorem1'", file=sys.stderr)
        return 2
    try:
        from proofs.theorem1 import PREMISES, check_theorem1
        results = check_theorem1(timeout_ms=args.timeout_ms)
    except ImportError as exc:
        print(f"simplex-drive prove: needs the optional extra 'proofs' (z3-solver): {exc}", file=sys.stderr)
        return 2
    for r in results:
        print(r.line())
    print("\nWhat discharges each premise of the theorem as the monitor runs (proofs/theorem1.md):")
    for premise, by, kind in PREMISES:
        print(f"* {premise}\n    by: {by}\n    evidence: {kind}")
    unknown = [r for r in results if r.status == "unknown"]
    if unknown:
        print(f"\n{len(unknown)} queries answered unknown (timeout {args.timeout_ms} ms): neither proved nor refuted")
    return 0 if all(r.proved for r in results) else 1


def _table1(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from reach.errors import SimplexDriveError
    from rta.eval.campaign import DUMMY_ROWS, ROWS, run_table1
    from rta.registry import SimplexSpec, parse

    try:
        dens = [float(x) for x in args.densities.split(",") if x.strip()]
    except ValueError:
        print(f"simplex-drive table1: expected --densities like 1,1.5,2, got {args.densities!r}", file=sys.stderr)
        return 2
    known = {name: label for label, name in ROWS + DUMMY_ROWS}
    if args.intervention not in (None, "switch", "filter"):
        print(
            f"simplex-drive table1: expected --intervention switch or filter, got {args.intervention!r}",
            file=sys.stderr,
        )
        return 2
    rows = None
    if args.rows:
        names = [x.strip() for x in args.rows.split(",") if x.strip()]
        bad = []
        for n in names:
            try:
                parse(n, "--rows")
            except SimplexDriveError:
                bad.append(n)
        if bad:
            print(f"simplex-drive table1: unknown rows {bad}; expected names of the registry, e.g. some of "
                  f"{sorted(known)}", file=sys.stderr)
            return 2
        rows = [(known.get(n, n), n) for n in names]
    if args.intervention == "filter":  # every Simplex row in filter mode
        filtered: dict[str, str] = {}
        for label, name in (rows if rows is not None else ROWS):
            spec = parse(name, "table1")
            if isinstance(spec, SimplexSpec) and spec.intervention != "filter":
                label, name = f"{label}, filter mode", replace(spec, intervention="filter").name
            filtered.setdefault(name, known.get(name, label))
        rows = [(label, name) for name, label in filtered.items()]
    try:
        rep = run_table1(args.out, episodes=args.episodes, densities=dens, workers=args.workers, backend=args.backend,
                         ray_address=args.ray_address, horizon_periods=args.horizon, rows=rows,
                         dummy=not args.no_dummy and rows is None, max_steps=args.max_steps, scenario=args.scenario)
    except SimplexDriveError as exc:
        print(f"simplex-drive table1: {exc}", file=sys.stderr)
        return 2
    print(Path(args.out, "table1.md").read_text())
    print(f"wrote {args.out}/table1.json, table1.md, table1.csv, table1_bars.png, min_gap.png")
    failed = sum(r["metrics"].get("failed_episodes", 0) for r in rep["rows"] if not r["not_built"])
    return 0 if failed == 0 else 1


def _render(args: argparse.Namespace) -> int:
    from reach.errors import SimplexDriveError
    from rta.render import render_episode

    try:
        summ = render_episode(args.controller, args.seed, args.out, density=args.density, advanced=args.advanced,
                              horizon_periods=args.horizon, steps=args.steps, scenario=args.scenario)
    except SimplexDriveError as exc:
        print(f"simplex-drive render: {exc}", file=sys.stderr)
        return 2
    print(json.dumps(summ))
    return 0


def _verify(args: argparse.Namespace) -> int:
    from proofs.cells import Region
    from proofs.cell_samples import ProvenCellFalsifiedError
    from proofs.verify import verify
    from reach.errors import SimplexDriveError

    if args.guard not in ("backup", "none"):
        print(f"simplex-drive verify: expected --guard backup or none, got {args.guard!r}", file=sys.stderr)
        return 2
    obs = "all" if args.obligation == "all" else tuple(x.strip().upper() for x in args.obligation.split(","))
    try:
        regions = Region.load(args.region) if args.region else None
        rep = verify(args.controller, obs, regions, args.out, workers=args.workers, backend=args.backend,
                     guarded=args.guard == "backup", horizon_periods=args.horizon, samples=args.samples,
                     premise=args.premise, proven_samples=args.proven_samples)
    except ProvenCellFalsifiedError as exc:  # a proof contradicted by the simulator: its own exit code
        print(f"simplex-drive verify: {exc}", file=sys.stderr)
        return 4
    except SimplexDriveError as exc:
        print(f"simplex-drive verify: {exc}", file=sys.stderr)
        return 2
    print(Path(args.out, "report.md").read_text())
    res = rep["results"]
    errors = [(po, r["first_error"]) for po, r in res.items() if r.get("error")]
    if errors:  # a controller that raises or answers the wrong type: exit 3, distinct from "falsified" (1)
        print(f"simplex-drive verify: ERROR in {errors[0][0]}: {errors[0][1]}", file=sys.stderr)
        return 3
    failed = any(
        not r.get("holds", True) and (po in ("PO1", "PO2", "LEMMA") or r.get("falsified", 0)) for po, r in res.items()
    )
    return 1 if failed else 0


def _recoverable_region(args: argparse.Namespace) -> int:
    from proofs.cells import Region
    from proofs.recoverable_region import recoverable_region
    from proofs.verify import DEFAULT_REGIONS
    from reach.errors import SimplexDriveError

    try:
        regions = Region.load(args.region) if args.region else list(DEFAULT_REGIONS)
        adv = None
        if args.advanced:
            from proofs.verify import controller_spec_from_name

            adv = controller_spec_from_name(args.advanced)
        bad = 0
        for reg in regions:
            res = recoverable_region(reg, adv, gaps=args.gaps, rel_speeds=args.rel_speeds, steps=args.steps,
                                     workers=args.workers, out_dir=args.out)
            comp = res["completeness"]
            print(
                f"{reg.kind}: {res['in_phi_safe']} points in phi_safe, computed phi_rec {res['computed_recoverable']}, "
                f"recovered in simulation {res['simulated_recoverable']}, unsound {res['unsound_points']}, "
                "completeness "
                f"{'n/a' if comp is None else f'{100 * comp:.0f}%'} ({res['wall_s']} s) -> "
                f"{args.out}/recoverable_{reg.kind}.png"
            )
            bad += res["unsound_points"]
    except SimplexDriveError as exc:
        print(f"simplex-drive recoverable-region: {exc}", file=sys.stderr)
        return 2
    return 1 if bad else 0


def _snapshot(args: argparse.Namespace) -> int:
    from reach.errors import SimplexDriveError
    from rta.snapshot import snapshot

    try:
        print(json.dumps(snapshot(args.seed, args.step, args.out, scenario=args.scenario, density=args.density,
                                  advanced=args.advanced, horizon_periods=args.horizon)))
    except SimplexDriveError as exc:
        print(f"simplex-drive snapshot: {exc}", file=sys.stderr)
        return 2
    return 0


def _replay(args: argparse.Namespace) -> int:
    from reach.errors import SimplexDriveError
    from rta.trace import Trace, run_trace

    text = args.trace
    try:
        if not text.lstrip().startswith("{"):
            p = Path(text)
            if not p.exists():
                print(
                    f"simplex-drive replay: expected a trace file or its JSON text, got {text!r} (no such file)",
                    file=sys.stderr,
                )
                return 2
            try:
                text = p.read_text()
            except (UnicodeDecodeError, OSError) as exc:
                print(f"simplex-drive replay: {p} is not a JSON text file: {exc}", file=sys.stderr)
                return 2
        trace = Trace.from_json(text)  # validated (also the earlier formats): a malformed one is a typed error
        res = run_trace(trace, gif=args.gif)
    except SimplexDriveError as exc:
        print(f"simplex-drive replay: {exc}", file=sys.stderr)
        return 2
    print(f"trace: {trace.describe()}")
    for i, (m, c, src, why) in enumerate(zip(res.modes, res.commands, res.sources, res.reasons, strict=True)):
        print(f"  t={trace.period_s * i:5.1f}s  {m}  a={c[0]:+.2f} m/s2  delta={c[1]:+.3f} rad  [{src}]  {why}")
    if res.ok:
        done = {
            "ac": "invariant held, no collision, replay identical",
            "guarded": "s in phi_safe throughout, no collision the ego is responsible for",
            "alone": "s in phi_safe throughout, no collision the ego is responsible for",
        }
        print(f"ok: {res.steps} steps, {done[trace.role]}")
        return 0
    for v in res.violations:
        print(f"VIOLATION: {v}")
    return 1


def _report(args: argparse.Namespace) -> int:
    from reach.errors import SimplexDriveError
    from rta.eval.results import DEFAULT_CAMPAIGNS, write_results

    campaigns = [x.strip() for x in args.campaigns.split(",") if x.strip()] if args.campaigns else list(
        DEFAULT_CAMPAIGNS)
    try:
        written = write_results(campaigns, args.out, root=".", verification=args.verification)
    except SimplexDriveError as exc:
        print(f"simplex-drive report: {exc}", file=sys.stderr)
        return 2
    for p in written:
        print(f"wrote {p}")
    return 0


def _bad_options(args: argparse.Namespace, **limits: tuple[float, str]) -> str:
    """The first option below its limit, as 'expected --NAME to be WHAT, got VALUE' ('' if none).
    A limit of 0.0 is exclusive (> 0), an integer limit inclusive."""
    for name, (low, what) in limits.items():
        v = getattr(args, name, None)
        if v is None:
            continue
        if (isinstance(low, float) and not v > low) or (isinstance(low, int) and v < low):
            return f"expected --{name.replace('_', '-')} to be {what}, got {v}"
    return ""


class _Fmt(argparse.ArgumentDefaultsHelpFormatter):
    """Every option's help with its default (``--help``), unless the help names it already."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if "default" in text or action.default in (None, False, argparse.SUPPRESS) or action.required:
            return text
        return text + " (default: %(default)s)"


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(
        prog="simplex-drive", description="Runtime safety assurance toolkit for highway-env driving policies."
    )
    sub = ap.add_subparsers(dest="command", required=True)
    rd = sub.add_parser(
        "reach-demo",
        help="compute a flowpipe and draw sampled trajectories over it",
        description="compute a flowpipe and draw sampled trajectories over it",
        formatter_class=_Fmt,
    )
    rd.add_argument("--out", default="out/reach-demo", help="output folder (PNG + JSON)")
    rd.add_argument("--periods", type=int, default=4, help="policy periods of 0.5 s")
    rd.add_argument("--samples", type=int, default=300, help="sampled trajectories")
    rd.add_argument("--seed", type=int, default=0, help="random seed of the sampled trajectories")
    rd.set_defaults(func=_reach_demo)
    ev = sub.add_parser(
        "evaluate",
        help="seeded episodes of the Table II scenario with one controller",
        description="seeded episodes of the Table II scenario with one controller",
        formatter_class=_Fmt,
    )
    ev.add_argument(
        "--controller",
        default="orca-drive",
        help="a registry name (docs/evaluation.md, Controllers): orca-drive, avo, ppo, ppo-fast, ppo-shield, dqn-idm, "
        "idm-mobil, dummy-slow, dummy-aggressive, toward-nearest, simplex/<ac>[+filter][+bcfilter][/k<K>], an MLP "
        "policy's .pt, module:attr (your own; the current directory is on the import path), or simplex (the "
        "monitor with --advanced)",
    )
    ev.add_argument(
        "--advanced",
        default="ppo-shield",
        help="with --controller simplex: the AC (dummy-slow, dummy-aggressive, ppo, ppo-fast, ppo-shield, avo, "
        "toward-nearest, an MLP policy's .pt or module:attr; default the headline AC of Table I)",
    )
    ev.add_argument("--density", type=float, default=1.5, help="vehicles_density of the Table II scenario (> 0)")
    ev.add_argument("--episodes", type=int, default=5, help="number of seeded episodes (>= 1)")
    ev.add_argument("--seed", type=int, default=0, help="seed of the first episode (episodes use seed, seed+1, ...)")
    ev.add_argument("--workers", type=int, default=1, help="parallel worker processes")
    ev.add_argument(
        "--max-steps", type=int, default=200, help="policy steps per episode (one every 0.5 s: 200 = 100 s)"
    )
    ev.add_argument(
        "--horizon", type=int, default=1, help="with --controller simplex: k of Eq. (1), periods (docs/evaluation.md)"
    )
    ev.add_argument("--scenario", default="table2", help="table2 or blocked-lane (crashed vehicles in the ego's lane)")
    ev.add_argument("--intervention", default=None,
                    help="with --controller simplex: switch (the paper's, default) or filter (minimal intervention)")
    ev.add_argument("--json", default=None, help="write metrics and per-episode records here")
    ev.set_defaults(func=_evaluate)
    tr = sub.add_parser(
        "train",
        help="train the attention PPO or the DQN & IDM baseline (weights-only checkpoints, resumable)",
        description="train the attention PPO or the DQN & IDM baseline (weights-only checkpoints, resumable)",
        formatter_class=_Fmt,
    )
    tr.add_argument("algo", help="ppo or dqn-idm")
    tr.add_argument("--timesteps", type=int, required=True, help="total timesteps (including those already trained)")
    tr.add_argument("--seed", type=int, default=0, help="training seed")
    tr.add_argument("--out", required=True, help="checkpoint folder")
    tr.add_argument("--resume", action="store_true", help="continue from the checkpoint in --out")
    tr.add_argument("--envs", type=int, default=2, help="parallel training environments")
    tr.add_argument("--checkpoint-every", type=int, default=10_000, help="timesteps between checkpoints in --out")
    tr.add_argument("--init-from", default=None, help="ppo: start from this checkpoint's policy weights (fine-tuning)")
    tr.add_argument(
        "--speed-scale", type=float, default=None, help="ppo: s of the speed term -0.2|v-20|/s (default 20)"
    )
    tr.add_argument("--alive-bonus", type=float, default=None,
                    help="ppo: reward added to every step without a collision (default 0)")
    tr.add_argument("--start-speed-prob", type=float, default=None,
                    help="ppo: share of episodes whose ego starts at a random speed in [10, 20] m/s (default 0)")
    tr.add_argument(
        "--shielded",
        action="store_true",
        help="ppo: train through the Simplex shield (ORCA-Drive as BC, k = 1): the monitor decides what is applied",
    )
    tr.add_argument("--intervention-penalty", type=float, default=None,
                    help="ppo --shielded: reward on every step the proposal was not applied (default -0.5)")
    tr.add_argument("--lane-penalty", type=float, default=None,
                    help="ppo: reward on every step outside the target lane (default 0)")
    tr.set_defaults(func=_train)
    pv = sub.add_parser(
        "prove", help="machine-check a theorem (z3)", description="machine-check a theorem (z3)", formatter_class=_Fmt
    )
    pv.add_argument("theorem", help="theorem1")
    pv.add_argument(
        "--timeout-ms",
        type=int,
        default=20_000,
        help="z3's budget per query, in ms (default 20000); a query that runs out is 'unknown', never a proof",
    )
    pv.set_defaults(func=_prove)
    t1 = sub.add_parser(
        "table1",
        help="every row of Table I on the same seeds, resumable, with a report",
        description="every row of Table I on the same seeds, resumable, with a report",
        formatter_class=_Fmt,
    )
    t1.add_argument("--episodes", type=int, default=50, help="episodes per (row, density), seeds 0..N-1")
    t1.add_argument("--densities", default="1,1.5,2", help="comma-separated vehicles_density values")
    t1.add_argument("--workers", type=int, default=1, help="parallel worker processes")
    t1.add_argument("--backend", default="local", help="local (process pool) or ray")
    t1.add_argument(
        "--ray-address", default=None, help="with --backend ray: the cluster address (default: a local Ray)"
    )
    t1.add_argument("--horizon", type=int, default=1, help="k of Eq. (1) for the Simplex rows")
    t1.add_argument(
        "--rows", default=None, help="comma-separated controller names (default: every row and the dummy-AC rows)"
    )
    t1.add_argument("--no-dummy", action="store_true", help="leave out the dummy-AC experiment")
    t1.add_argument("--scenario", default="table2", help="table2 or blocked-lane (crashed vehicles in the ego's lane)")
    t1.add_argument("--intervention", default=None, help="switch (default) or filter: the Simplex rows' intervention")
    t1.add_argument("--max-steps", type=int, default=200, help="policy steps per episode")
    t1.add_argument(
        "--out", default="out/table1", help="output folder (records, report.md, plots; a run resumes from it)"
    )
    t1.set_defaults(func=_table1)
    rn = sub.add_parser(
        "render",
        help="an episode as a GIF: highway-env's frames with the mode and the reachable sets",
        description="an episode as a GIF: highway-env's frames with the mode and the reachable sets",
        formatter_class=_Fmt,
    )
    rn.add_argument("--controller", default="simplex", help="simplex or any evaluate controller")
    rn.add_argument(
        "--advanced", default="ppo-shield", help="with --controller simplex: the AC (a built-in name or module:attr)"
    )
    rn.add_argument("--seed", type=int, default=0, help="episode seed")
    rn.add_argument("--density", type=float, default=1.5, help="vehicles_density of the scenario")
    rn.add_argument("--horizon", type=int, default=1, help="with --controller simplex: k of Eq. (1)")
    rn.add_argument("--steps", type=int, default=60, help="policy steps to render")
    rn.add_argument("--scenario", default="table2", help="table2 or blocked-lane")
    rn.add_argument("--out", default="out/episode.gif", help="the GIF to write")
    rn.set_defaults(func=_render)
    vf = sub.add_parser(
        "verify",
        help="proof obligations PO1-PO4 and the stopped-invariance lemma for a controller, with a report",
        description="proof obligations PO1-PO4 and the stopped-invariance lemma for a controller, with a report",
        formatter_class=_Fmt,
    )
    vf.add_argument(
        "--controller",
        required=True,
        help="a registry name but simplex/...: orca-drive, ppo, ppo-fast, ppo-shield, avo, dqn-idm, dummy-slow, "
        "dummy-aggressive, toward-nearest, an MLP policy's .pt file (MLPPolicy.save), or module:attr (the current "
        "directory is on the import path)",
    )
    vf.add_argument(
        "--obligation", default="all", help="PO1, PO2, PO3, PO4, LEMMA (comma-separated) or all (the default)"
    )
    vf.add_argument(
        "--region",
        default=None,
        help="a JSON file with a region or a list of regions (default: leader and follower grids)",
    )
    vf.add_argument("--out", default="out/verify", help="output folder (report.json, report.md, maps, traces/)")
    vf.add_argument("--proven-samples", type=int, default=None,
                    help="random points per proven PO3/PO4 cell simulated in highway-env besides its corners and "
                         "centre (negative: none; default: SIMPLEX_DRIVE_PROVEN_SAMPLES or 1); a failure exits 4")
    vf.add_argument("--workers", type=int, default=1, help="parallel worker processes over cells")
    vf.add_argument("--backend", default="local", help="local or ray")
    vf.add_argument(
        "--guard", default="backup", help="PO3: 'backup' (the toolkit's BC) or 'none' (the controller alone)"
    )
    vf.add_argument(
        "--premise", default="certified", help="PO3 falsification premise: certified (phi_inv) or phi_safe (literal)"
    )
    vf.add_argument("--horizon", type=int, default=1, help="PO4: k periods")
    vf.add_argument(
        "--samples", type=int, default=4, help="random samples per cell for falsification (besides corners, centre)"
    )
    vf.set_defaults(func=_verify)
    rr = sub.add_parser(
        "recoverable-region",
        help="phi_rec over grids of relative states, beside simulated recovery",
        description="phi_rec over grids of relative states, beside simulated recovery",
        formatter_class=_Fmt,
    )
    rr.add_argument(
        "--region", default=None, help="a JSON file with a region or a list (default: leader and follower grids)"
    )
    rr.add_argument(
        "--advanced", default=None, help="the AC of Definition 1 (default: dummy-slow ahead, a lane change beside)"
    )
    rr.add_argument("--gaps", type=int, default=13, help="grid points along the gap axis")
    rr.add_argument("--rel-speeds", type=int, default=11, help="grid points along the relative-speed axis")
    rr.add_argument("--steps", type=int, default=24, help="simulated periods of the ground truth")
    rr.add_argument("--workers", type=int, default=1, help="parallel worker processes")
    rr.add_argument("--out", default="out/recoverable-region", help="output folder (PNG and JSON per region)")
    rr.set_defaults(func=_recoverable_region)
    sn = sub.add_parser(
        "snapshot",
        help="one step drawn from above (reachable sets) and in ORCA's velocity space",
        description="one step drawn from above (reachable sets) and in ORCA's velocity space",
        formatter_class=_Fmt,
    )
    sn.add_argument("--scenario", default="blocked-lane", help="table2 or blocked-lane")
    sn.add_argument("--seed", type=int, default=0, help="episode seed")
    sn.add_argument("--step", type=int, default=6, help="the policy step to draw")
    sn.add_argument("--density", type=float, default=1.5, help="vehicles_density of the scenario")
    sn.add_argument("--advanced", default="ppo-shield",
                    help="the AC behind the monitor (a built-in name or module:attr)")
    sn.add_argument("--horizon", type=int, default=1, help="k of Eq. (1)")
    sn.add_argument("--out", default="out/snapshot.png", help="the PNG to write")
    sn.set_defaults(func=_snapshot)
    rp = sub.add_parser(
        "replay",
        help="replay a trace (a failing property's or a counterexample) in highway-env",
        description="replay a trace (a failing property's or a counterexample) in highway-env",
        formatter_class=_Fmt,
    )
    rp.add_argument("trace", help="a trace JSON file, or the JSON text itself")
    rp.add_argument("--gif", default=None, help="also draw the replay to this GIF")
    rp.set_defaults(func=_replay)
    rt = sub.add_parser(
        "report",
        help="regenerate docs/results.md from stamped campaign folders",
        description="regenerate docs/results.md from campaign folders, each with its provenance (or its lack)",
        formatter_class=_Fmt,
    )
    rt.add_argument("--campaigns", default=None,
                    help="comma-separated campaign folders, the headline first (default: docs/table1, then the "
                         "archived campaigns the page cites)")
    rt.add_argument("--out", default="docs/results.md", help="the page to write")
    rt.add_argument("--verification", default=None,
                    help="also write verification.md beside --out from this folder of verify runs "
                         "(e.g. docs/verification)")
    rt.set_defaults(func=_report)
    return ap


def main(argv: list[str] | None = None) -> int:
    if "" not in sys.path and os.getcwd() not in sys.path:
        sys.path.insert(0, os.getcwd())  # a user's module:attr controller in the current directory
    args = build_parser().parse_args(argv)
    if getattr(args, "periods", 1) < 1:
        print("simplex-drive: --periods must be >= 1", file=sys.stderr)
        return 2
    return int(args.func(args))


if __name__ == "__main__":
    raise SystemExit(main())
