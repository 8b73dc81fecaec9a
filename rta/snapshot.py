"""The paper's Fig. 5 snapshot: one step of an episode drawn from above and in velocity space.

``snapshot(seed, step, out, scenario="blocked-lane")`` runs the Simplex controller (ORCA-Drive
as BC, the given AC, horizon ``k``) to policy step ``step`` and draws, left, the road with the
ego (blue), normal vehicles (grey) and crashed ones (red), the footprint the ego's reachable sets behind that
decision occupy (each flowpipe's step sets, every second one) and, right, ORCA-Drive's velocity space at that state:
its half-planes (the permitted side shaded lightly), the preferred and the chosen velocity.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from reach.errors import InvalidInputError
from rta.registry import HEADLINE_AC

__all__ = ["snapshot"]


def snapshot(seed: int, step: int, out: str | Path, *, scenario: str = "blocked-lane", density: float = 1.5,
             advanced: str = HEADLINE_AC, horizon_periods: int | None = None) -> dict[str, Any]:
    """Draw policy step ``step`` of one episode of the monitor with ``advanced`` as its AC (a name
    of :func:`rta.registry.parse` that may follow ``simplex/``; ``horizon_periods`` where it
    gives no ``/k``) to ``out``; returns a summary."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    import rta.closed_loop as closed_loop
    from rta.controllers import OrcaDrive
    from rta.highway import make_env
    from rta.highway.scenarios import scenario_overrides
    from rta.registry import SimplexSpec, build, parse

    if step < 0:
        raise InvalidInputError(f"snapshot: expected step >= 0, got {step}")
    spec = parse(f"simplex/{advanced}", "snapshot", horizon_periods=horizon_periods)
    assert isinstance(spec, SimplexSpec)
    ctrl = build(spec, "snapshot")
    ctrl.reset()
    env = make_env(density, seed=seed, **scenario_overrides(scenario, seed))
    dec = None
    for st in closed_loop.run(env, closed_loop.policy(ctrl), step + 1):
        world, dec = st.world, st.decision
        if st.index == step:
            break
        if st.collided:
            raise InvalidInputError(f"snapshot: the ego crashed at step {st.index + 1}, before step {step}")
    else:
        raise InvalidInputError(f"snapshot: the episode ended before step {step}")
    env.close()
    assert dec is not None
    orca = OrcaDrive()
    od = orca.decide(world)
    fig, (ax, axv) = plt.subplots(2, 1, figsize=(12, 7.5), gridspec_kw={"height_ratios": [1, 1.6]})
    ego = world.ego
    x0 = ego.x_m
    for y in (-2.0, 2.0, 6.0, 10.0):
        ax.axhline(y, color="k", lw=1.0 if y in (-2.0, 10.0) else 0.5, ls="-" if y in (-2.0, 10.0) else "--")
    colours = {
        "ac_horizon": "tab:green",
        "ac_recovery": "tab:blue",
        "bc_recovery": "tab:orange",
        "backup_from_state": "tab:purple",
    }
    for key, fp in dec.flowpipes.items():
        # the footprint occupied over each step set (its (x, y) hull grown by the ego's box)
        for j, S in enumerate(fp.step_sets[1::2]):
            h = S.interval_hull()
            lo_x, lo_y = float(h.lower[0]) - x0 - ego.length_m / 2, float(h.lower[1]) - ego.width_m / 2
            w_x = float(h.upper[0] - h.lower[0]) + ego.length_m
            w_y = float(h.upper[1] - h.lower[1]) + ego.width_m
            ax.add_patch(Rectangle((lo_x, lo_y), w_x, w_y, facecolor="none", edgecolor=colours.get(key, "k"), lw=0.6,
                                   alpha=0.8, label=key if j == 0 else None))
    for o in world.others:
        if abs(o.x_m - x0) > 90:
            continue
        c = "tab:red" if o.crashed else "0.55"
        ax.add_patch(Rectangle((o.x_m - x0 - o.length_m / 2, o.y_m - o.width_m / 2), o.length_m, o.width_m, color=c))
    ax.add_patch(Rectangle((-ego.length_m / 2, ego.y_m - ego.width_m / 2), ego.length_m, ego.width_m, color="tab:blue"))
    ax.set_xlim(-30, 90)
    ax.set_ylim(10.5, -2.5)  # highway-env's y grows downward on screen
    ax.set_aspect("equal")
    ax.set_xlabel("x - x_ego (m)")
    ax.set_ylabel("y (m)")
    ax.legend(loc="upper right", fontsize=7)
    ax.set_title(
        f"{scenario}, seed {seed}, t = {0.5 * step:.1f} s: mode {dec.mode.value} [{dec.source}] — {dec.reason[:90]}",
        fontsize=8,
    )
    # velocity space
    vx = np.linspace(-2, 24, 261)
    vy = np.linspace(-5, 5, 101)
    X, Y = np.meshgrid(vx, vy)
    ok = np.ones_like(X, dtype=bool)
    for ln in od.orca_lines:
        d = ln.direction
        cross = d[0] * (Y - ln.point[1]) - d[1] * (X - ln.point[0])
        ok &= cross >= 0
        t = np.linspace(-30, 30, 2)
        axv.plot(ln.point[0] + t * d[0], ln.point[1] + t * d[1], color="tab:red", lw=0.7)
    axv.contourf(X, Y, ok.astype(float), levels=[0.5, 1.5], colors=["tab:green"], alpha=0.15)
    axv.plot(*ego.velocity, "ko", label="current")
    axv.plot(*od.preferred, "b*", ms=10, label="preferred")
    axv.plot(*od.velocity, "g^", ms=8, label="ORCA-Drive's choice" + (" (fallback)" if od.used_fallback else ""))
    axv.set_xlim(vx[0], vx[-1])
    axv.set_ylim(vy[-1], vy[0])
    axv.set_xlabel("v_x (m/s)")
    axv.set_ylabel("v_y (m/s)")
    axv.set_title(f"ORCA half-planes ({len(od.orca_lines)}; permitted region shaded)", fontsize=9)
    axv.legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    outp = Path(out)
    outp.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(outp, dpi=120)
    plt.close(fig)
    return {"out": str(outp), "mode": dec.mode.value, "source": dec.source, "orca_lines": len(od.orca_lines),
            "crashed_vehicles": sum(o.crashed for o in world.others)}
