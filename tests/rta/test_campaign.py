"""The Table I campaign: rows on the same seeds, per-episode records, resumption, report."""

from __future__ import annotations

import json

import numpy as np
import pytest

from reach.errors import InvalidInputError
from rta.campaign import load_records, run_table1
from rta.highway.adapter import world_from_env


def test_tiny_campaign_writes_every_report_and_resumes(tmp_path) -> None:
    rows = [("ORCA-Drive", "orca-drive"), ("Simplex-Drive", "simplex/dummy-slow"), ("Missing", "not-a-controller")]
    rep = run_table1(tmp_path, episodes=2, densities=[1.5], rows=rows, dummy=False, max_steps=3, progress=False)
    for name in ("table1.json", "table1.md", "table1.csv", "table1_bars.png", "min_gap.png", "episodes.jsonl"):
        assert (tmp_path / name).exists(), name
    recs = load_records(tmp_path / "episodes.jsonl")
    assert len(recs) == 6  # 3 rows x 2 seeds, the unbuilt row recorded too
    by_row = {r["row"]: r for r in rep["rows"]}
    assert by_row["Missing"]["not_built"] and not by_row["ORCA-Drive"]["not_built"]
    assert [e["seed"] for e in by_row["ORCA-Drive"]["per_episode"]] == [0, 1]
    assert by_row["Simplex-Drive"]["controller"] == "simplex/dummy-slow/k1"
    assert by_row["Simplex-Drive"]["metrics"]["bc_active_ratio"] is not None
    assert "not built" in (tmp_path / "table1.md").read_text()
    # an interrupted campaign: drop one record and tear the last line; a rerun redoes only that one
    lines = (tmp_path / "episodes.jsonl").read_text().splitlines()
    (tmp_path / "episodes.jsonl").write_text("\n".join(lines[:-1]) + "\n" + lines[-1][:20])
    assert all(json.loads(ln)["controller_spec"] for ln in lines[:-1])
    run_table1(tmp_path, episodes=2, densities=[1.5], rows=rows, dummy=False, max_steps=3, progress=False)
    assert len(load_records(tmp_path / "episodes.jsonl")) == 6
    assert len((tmp_path / "episodes.jsonl").read_text().splitlines()) == 6  # 5 kept, the torn one dropped, 1 redone


def test_bad_campaign_arguments(tmp_path) -> None:
    with pytest.raises(InvalidInputError, match="episodes >= 1"):
        run_table1(tmp_path, episodes=0)
    with pytest.raises(InvalidInputError, match="backend"):
        run_table1(tmp_path, episodes=1, densities=[1.0], rows=[("ORCA-Drive", "orca-drive")], dummy=False,
                   max_steps=1, backend="slurm", progress=False)
    with pytest.raises(InvalidInputError, match="scenario"):
        run_table1(tmp_path, episodes=1, scenario="fog")


def test_idm_mobil_drives_the_ego_inside_highway_env() -> None:
    from rta.evaluation import run_episode
    from rta.highway.idm_mobil import IdmMobil

    seen: list[float] = []
    rec = run_episode(IdmMobil(), 1.0, 0, max_steps=6,
                      step_hook=lambda k, w, cmd: seen.append(sum(o.speed_mps for o in w.others) / len(w.others)))
    assert rec.error is None and rec.steps == 6 and rec.avg_speed_mps > 10.0
    # the traffic speed: the mean over the six steps of the other vehicles' mean speed after
    # each step; the hook sees the world before each step, so seen[1:] are the first five
    # of those and the sixth (what remains) is another mean speed of IDM vehicles at 15 m/s
    assert 10.0 < rec.traffic_speed_mps <= 15.0 + 1e-9
    assert 10.0 < 6 * rec.traffic_speed_mps - sum(seen[1:]) <= 15.0 + 1e-9


def test_blocked_lane_scenario_puts_crashed_vehicles_in_the_ego_lane() -> None:
    from rta.highway import make_env

    w = world_from_env(make_env(1.5, seed=0, blocked_lane=True))
    blocked = [o for o in w.others if o.crashed]
    assert len(blocked) == 2
    assert all(abs(o.y_m - w.ego.y_m) < 0.5 and o.speed_mps == 0.0 and o.x_m > w.ego.x_m + 30 for o in blocked)


def test_render_writes_a_gif_with_the_mode_overlaid(tmp_path) -> None:
    from PIL import Image

    from rta.render import render_episode

    out = tmp_path / "ep.gif"
    summ = render_episode("simplex", 1, out, advanced="dummy-slow", steps=3)
    assert summ["frames"] == 3 and summ["ac_frames"] + summ["bc_frames"] == 3
    im = Image.open(out)
    assert im.n_frames == 3
    assert np.asarray(im.convert("RGB")).mean() > 20  # highway-env drew the road (not a blank frame)
    with pytest.raises(InvalidInputError, match=".gif"):
        render_episode("simplex", 1, tmp_path / "ep.mp4", steps=1)


_TIMING = ("decision_ms_median", "decision_ms_p99", "env_step_ms_median")


def _untimed(report: dict) -> list:
    rows = []
    for row in report["rows"]:
        eps = [{k: v for k, v in e.items() if k not in _TIMING and k != "extra"} for e in row["per_episode"]]
        m = {k: v for k, v in row["metrics"].items() if k not in _TIMING}
        rows.append((row["row"], row["density"], m, eps))
    return rows


def test_resumed_campaign_gives_the_same_table_as_an_uninterrupted_one(tmp_path) -> None:
    rows = [("ORCA-Drive", "orca-drive"), ("Simplex-Drive", "simplex/dummy-slow")]
    kw = {"episodes": 2, "densities": [1.0], "rows": rows, "dummy": False, "max_steps": 4, "progress": False}
    full = run_table1(tmp_path / "full", **kw)
    part = tmp_path / "part"
    run_table1(part, **{**kw, "episodes": 1})  # interrupted after the first seed of every row
    resumed = run_table1(part, **kw)
    assert _untimed(resumed) == _untimed(full)


def test_local_and_ray_backends_agree(tmp_path) -> None:
    ray = pytest.importorskip("ray")
    try:
        ray.init(include_dashboard=False, log_to_driver=False, num_cpus=2)
    except Exception as exc:  # an environment that cannot start Ray (no shared memory, ...)
        pytest.skip(f"Ray is installed but could not start here: {exc}")
    rows = [("ORCA-Drive", "orca-drive")]
    kw = {"episodes": 2, "densities": [1.5], "rows": rows, "dummy": False, "max_steps": 4, "progress": False}
    local = run_table1(tmp_path / "local", **kw)
    try:
        ray_rep = run_table1(tmp_path / "ray", backend="ray", **kw)
        from proofs.cells import Region
        from proofs.verify import verify

        region = Region(kind="leader", gap_m=(20.0, 40.0, 1), rel_speed_mps=(-5.0, 5.0, 2))
        v_local = verify("orca-drive", ("PO3",), [region], tmp_path / "v-local", samples=0, progress=False)
        v_ray = verify("orca-drive", ("PO3",), [region], tmp_path / "v-ray", samples=0, backend="ray", progress=False)
    finally:
        ray.shutdown()
    assert _untimed(local) == _untimed(ray_rep)
    assert [c["status"] for c in v_local["cells"]] == [c["status"] for c in v_ray["cells"]]


def test_blocked_lane_snapshot(tmp_path) -> None:
    from rta.snapshot import snapshot

    out = snapshot(0, 2, tmp_path / "snap.png", advanced="dummy-slow")
    assert (tmp_path / "snap.png").stat().st_size > 10_000
    assert out["crashed_vehicles"] == 2 and out["orca_lines"] >= 1
