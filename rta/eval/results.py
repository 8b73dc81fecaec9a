"""``docs/results.md`` (and ``docs/verification.md``) generated from the campaigns and runs
themselves (``simplex-drive report``): nothing on either page is typed by hand.

Each campaign folder (``campaign.json``, ``table1.md``, ``episodes.jsonl``) becomes one section:
its command, its provenance (:func:`rta.eval.report.campaign_provenance`) and, labelled so, what
is known of the code that ran it:

* **unstamped**: the campaign ran before campaigns were stamped; the page gives the commit that
  first added its folder (the code that ran it is at or before that commit);
* **older code**: the stamp's commit differs from ``HEAD`` in files under ``rta/``, ``reach/``
  or ``proofs/`` (:func:`rta.eval.provenance.changed_since`): the figures are those of that
  code, not necessarily of the code now;
* a stamp added afterwards says where its commit was recorded.

The first campaign is the headline (``docs/table1``); the others follow in the order given.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any

from rta.eval.provenance import changed_since
from rta.eval.report import campaign_provenance, provenance_line

__all__ = ["results_md", "verification_md", "write_results", "DEFAULT_CAMPAIGNS", "campaign_labels"]

#: the campaigns of docs/results.md, headline first (paths from the repository root)
DEFAULT_CAMPAIGNS = ("docs/table1", "docs/archive/table1_v9", "docs/archive/table1_v3",
                     "docs/archive/table1_blocked_v8")


def _git(args: list[str], cwd: Path) -> str | None:
    try:
        r = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    return r.stdout if r.returncode == 0 else None


def _added_in(folder: Path) -> str | None:
    """The commit that first added ``folder/episodes.jsonl``, followed back through exact moves
    (``-M100%``: a move, never a similar campaign elsewhere)."""
    top = _git(["rev-parse", "--show-toplevel"], folder)
    if top is None:
        return None
    root = Path(top.strip())
    path = (folder / "episodes.jsonl").resolve().relative_to(root.resolve()).as_posix()
    out = _git(["log", "--follow", "-M100%", "--diff-filter=A", "--format=%h", "--", path], root)
    lines = (out or "").split()
    return lines[-1] if lines else None


def campaign_labels(folder: Path, prov: dict[str, Any]) -> list[str]:
    """The labels of a campaign: unstamped, or from older code (with how many code files changed)."""
    if not prov.get("stamped"):
        added = _added_in(folder)
        return ["**Unstamped**: run before campaigns were stamped"
                + (f"; its folder was first committed in `{added}` (the code that ran it is at or before that "
                   "commit)" if added else "") + "."]
    out = []
    commits = sorted({r.get("commit") for r in prov["runs"] if r.get("commit")})
    for c in commits:
        changed = changed_since(c)
        if changed is None:
            out.append(f"**Code unknown**: commit `{c[:10]}` is not in this checkout.")
        elif changed:
            shown = ", ".join(f"`{p}`" for p in changed[:6]) + (f" and {len(changed) - 6} more" if len(changed) > 6
                                                                 else "")
            out.append(f"**From older code**: since `{c[:10]}`, {len(changed)} files under rta/, reach/, proofs/ "
                       f"changed ({shown}); the figures are that code's.")
        else:
            out.append(f"Code unchanged since `{c[:10]}` under rta/, reach/, proofs/.")
    return out


def _command(meta: dict[str, Any], folder: str) -> str:
    rows = ",".join(r[1] for r in meta["rows"])
    return (f"simplex-drive table1 --rows {rows} --no-dummy --episodes {meta['episodes']} --densities "
            f"{','.join(f'{d:g}' for d in meta['densities'])} --horizon {meta['horizon_periods']} --scenario "
            f"{meta['scenario']} --max-steps {meta.get('max_steps', 200)} --out {folder}")


def _body(folder: Path) -> str:
    """``table1.md`` without its title and provenance lines, its headings one level down."""
    text = (folder / "table1.md").read_text().split("\n", 1)[1]
    lines = [ln for ln in text.splitlines() if not ln.startswith(("Provenance:", "**Provenance: none**"))]
    return "\n".join(("#" + ln) if ln.startswith("## ") else ln for ln in lines).strip()


def _section(folder: Path, docs: Path, root: Path, headline: bool) -> list[str]:
    meta = json.loads((folder / "campaign.json").read_text())
    from rta.eval.store import load_records

    recs = list(load_records(folder / "episodes.jsonl").values())
    prov = campaign_provenance(folder, meta, recs)
    rel = Path(os.path.relpath(folder, docs)).as_posix()
    shown = Path(os.path.relpath(folder, root)).as_posix()
    rows = ", ".join(f"{label}" for label, _ in meta["rows"])
    title = ("The headline campaign" if headline else "Campaign") + f": [`{shown}`]({rel})"
    lines = [f"## {title}", "", f"Scenario {meta['scenario']}, {meta['episodes']} episodes per row and density "
             f"(seeds 0-{meta['episodes'] - 1}), Simplex horizon k = {meta['horizon_periods']}; rows: {rows}.", ""]
    cmds = meta.get("commands")
    lines += [*(f"    {c}" for c in (cmds or [_command(meta, shown)])), ""]
    lines += [*([provenance_line(prov), ""] if prov.get("stamped") else []), *campaign_labels(folder, prov), ""]
    if (folder / "README.md").exists():
        lines += [f"Notes on this campaign: [`{shown}/README.md`]({rel}/README.md).", ""]
    lines += [_body(folder), ""]
    for png, alt in (("table1_bars.png", "bars"), ("min_gap.png", "minimum gap")):
        if (folder / png).exists():
            lines += [f"![{alt}]({rel}/{png})", ""]
    return lines


def results_md(campaigns: list[Path], docs: Path, root: Path) -> str:
    """The results page from ``campaigns`` (headline first); links relative to ``docs``."""
    lines = [
        "# Results: Table I on this machine",
        "",
        "Generated by `simplex-drive report` from the campaign folders below (per-episode records in "
        "`episodes.jsonl`, every row's metrics in `table1.json`, also `table1.csv`); do not edit by hand. "
        "Metrics are defined once in `rta/eval/` and in [`evaluation.md`](evaluation.md). Every campaign "
        "says where it came from: its provenance stamp (the commit, the tree, the configuration hash), or that it "
        "has none, and whether the code under rta/, reach/, proofs/ changed since. Older campaigns, and how to "
        "regenerate each: [`archive/README.md`](archive/README.md).",
        "",
    ]
    for i, c in enumerate(campaigns):
        lines += _section(c, docs, root, i == 0)
    return "\n".join(lines).rstrip() + "\n"


def write_results(campaigns: list[str | Path], out: str | Path, root: str | Path = ".",
                  verification: str | Path | None = None, verification_out: str | Path | None = None) -> list[Path]:
    """Write the results page to ``out`` (and ``verification_out`` from ``verification``)."""
    from reach.errors import InvalidInputError

    root, outp = Path(root).resolve(), Path(out).resolve()
    folders = [Path(c).resolve() for c in campaigns]
    missing = [str(c) for c in folders if not (c / "campaign.json").exists() or not (c / "table1.md").exists()]
    if missing or not folders:
        raise InvalidInputError(f"report: expected campaign folders with campaign.json and table1.md, got "
                                f"{missing or 'none'}")
    outp.parent.mkdir(parents=True, exist_ok=True)
    outp.write_text(results_md(folders, outp.parent, root))
    written = [outp]
    if verification is not None:
        v = Path(verification).resolve()
        vo = Path(verification_out).resolve() if verification_out else outp.parent / "verification.md"
        vo.write_text(verification_md(v, vo.parent))
        written.append(vo)
    return written


#: what verify does with every proven cell (proofs/cell_samples.py), as docs/verification.md says it
_PROVEN_SAMPLES = (
    '**Proven cells are also simulated** (`proofs/cell_samples.py`, `rta/highway/cell_sim.py`). `simplex-'
    'drive verify` runs every cell PO3 or PO4 proves in highway-env at its corners, its centre and `prove'
    'n_samples` random points (default 1; `verify(..., proven_samples=N)`, or `SIMPLEX_DRIVE_PROVEN_SAMPL'
    'ES=N` / `off` for the command line; a negative number switches it off), each point under every behav'
    'iour of the other vehicle from the declared model (docs/assumptions.md): `brake-now` (−6 m/s² from t'
    ' = 0 to a stop), `brake-delayed` (the same from a seeded step in 1–6), `accelerate-to-cap` (+6 m/s² '
    "to highway-env's 40 m/s), `queue-stop` (a leader: standing vehicles across every lane ahead, IDM's o"
    'wn braking to a stop) and `lane-change` (a standing vehicle ahead in its lane: MOBIL changes it — a '
    "leader out of the ego's lane, a follower into it behind the ego). The ego is driven as the proof clo"
    'ses the loop: PO3 the controller guarded by the certified backup (20 steps), PO4 the AC alone for k '
    'periods, then the backup `BrakeInLane` to a stop (trace controller `proofs.cell_samples:ac_then_back'
    "up__…`, the AC's spec encoded in the name). A sample fails where the true state leaves phi_safe or t"
    "he ego collides and is responsible (`run_trace`'s checks on the same run). The queue and lane-change"
    " worlds add standing vehicles to the cell's state, so they are run only where that world is itself c"
    "overed (PO3: certified at the point; PO4: the monitor's check of the AC's first command passes there"
    '), placed far enough ahead and moved farther until it is, else skipped and counted. The report gives'
    ' per proven cell its `samples` (`points`, `samples`, `passed`, `skipped`, per behaviour `run` / `pas'
    'sed` / `realised` — whether the lane change, stop or acceleration really happened — and `other_cause'
    'd_collisions`, runs that ended in a collision the other vehicle was responsible for, outside what th'
    'e obligations promise) and per obligation `proven_samples` (totals, passed/run per cell by region); '
    '`report.md` prints the same. **A failed sample is an error, never a quiet "proven"**: the cell\'s sta'
    'tus becomes `error`, its trace is written to `traces/<PO>_<region>_<i>_<j>_sample.json` (`simplex-dr'
    'ive replay` reproduces it), the report is written and `verify` raises `proofs.cell_samples.ProvenCel'
    'lFalsifiedError` (a `SimplexDriveError`) naming each cell, its behaviour, the violation and the trac'
    'e; `simplex-drive verify` prints that and exits 2.'
)


def verification_md(v: Path, docs: Path) -> str:
    """``docs/verification.md`` from the verification runs under ``v`` (each sub-folder's
    ``report.json`` / ``report.md``, ``commands.json``, ``recoverable/``, ``timing.json``)."""
    cmds = json.loads((v / "commands.json").read_text()) if (v / "commands.json").exists() else {}
    rel = Path(os.path.relpath(v, docs))
    lines = [
        "# Verification: the proof obligations and the recoverable region",
        "",
        "Generated by `simplex-drive report` from the runs under "
        f"[`{rel}`]({rel}); semantics in `proofs/` (module docstrings) and "
        "[`../proofs/theorem1.md`](../proofs/theorem1.md).",
        "Each run's command and wall time on this machine (2 cores, shared with the other runs named in "
        "`commands.json` when they overlapped) are given with it.",
        "",
    ]
    lines += [
        "## Summary",
        "",
        "| run | controller | obligation | guard / premise / k | cells | proven | falsified | open |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for sub in sorted(p for p in v.iterdir() if p.is_dir() and (p / "report.json").exists()):
        rj = json.loads((sub / "report.json").read_text())
        ctrl = rj["controller"].get("path") or rj["controller"].get("name") or rj["controller"]["kind"]
        for po in ("PO3", "PO4"):
            r = rj["results"].get(po)
            if r is None:
                continue
            how = (f"{'guarded' if rj['guarded'] else 'alone'}, {rj.get('premise', 'certified')}" if po == "PO3"
                   else f"k = {rj['horizon_periods']}")
            n = max(r["cells"], 1)
            lines.append(
                f"| `{sub.name}` | {ctrl} | {po} | {how} | {r['cells']} | {r['proven']} ({100 * r['proven'] / n:.0f}%) "
                "| "
                f"{r['falsified']} ({100 * r['falsified'] / n:.0f}%) | {r['open']} ({100 * r['open'] / n:.0f}%) |"
            )
    lines += [
        "",
        "Proven: the whole cell by reachable sets. Falsified: a sampled state of the premise whose highway-env run "
        "leaves phi_safe or collides with the ego responsible (trace under `traces/`, replay with `simplex-drive "
        "replay`). "
        "Open: neither. Error: the check raised — the controller crashed or answered the wrong type; `simplex-drive "
        "verify` "
        "then exits 3 (1: falsified; 0: nothing falsified). A black-box controller (unguarded BC, or an AC whose bound "
        "is vacuous) can only be falsified or "
        "left open.",
        "",
        _PROVEN_SAMPLES,
        "",
    ]
    for sub in sorted(p for p in v.iterdir() if p.is_dir() and (p / "report.md").exists()):
        rep = (sub / "report.md").read_text().split("\n", 1)[1].strip()
        c = cmds.get(sub.name, {})
        lines += [f"## `{sub.name}`", "", f"    {c.get('command', '(command not recorded)')}", "",
                  f"Wall time: {c.get('wall_s', 'n/a')} s.", "", rep.replace("`map_", f"`{rel}/{sub.name}/map_"), ""]
        for png in sorted(sub.glob("map_*.png")):
            lines.append(f"![{png.stem}]({rel}/{sub.name}/{png.name})")
        lines.append("")
    rr = v / "recoverable"
    if rr.exists():
        c = cmds.get("recoverable", {})
        lines += [
            "## Recoverable region",
            "",
            f"    {c.get('command', '')}",
            "",
            f"Wall time: {c.get('wall_s', 'n/a')} s.",
            "",
            "| region | points in phi_safe | computed phi_rec | recovered in simulation | unsound points | "
            "completeness |",
            "|---|---|---|---|---|---|",
        ]
        for f in sorted(rr.glob("recoverable_*.json")):
            r = json.loads(f.read_text())
            comp = r["completeness"]
            lines.append(
                f"| {r['region']['kind']} | {r['in_phi_safe']} | {r['computed_recoverable']} | "
                f"{r['simulated_recoverable']} | "
                f"{r['unsound_points']} | {'n/a' if comp is None else f'{100 * comp:.0f}%'} |"
            )
        lines.append("")
        for png in sorted(rr.glob("recoverable_*.png")):
            lines.append(f"![{png.stem}]({rel}/recoverable/{png.name})")
        lines.append("")
    if (v / "timing.json").exists():
        t = json.loads((v / "timing.json").read_text())
        lines += [
            "## Time of the default verification run",
            "",
            "| workers | wall s | cells | speed-up |",
            "|---|---|---|---|",
        ]
        base = t[0]["wall_s"]
        for row in t:
            lines.append(f"| {row['workers']} | {row['wall_s']} | {row['cells']} | {base / row['wall_s']:.2f} |")
        lines.append("")
    return "\n".join(lines) + "\n"
