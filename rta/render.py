"""Episode rendering: highway-env's own frames (offscreen) with the monitor overlaid.

``render_episode(controller, seed, out, density, ...)`` runs one seeded episode of the Table II
scenario and writes an animated GIF: every policy step is highway-env's ``rgb_array`` frame,
with the mode (AC green / BC red), the command's source and the time written on it and, for the
Simplex controller, the ego's reachable set of that decision (the AC's ``R(s, AC, kΔt)`` and
the backup's recovery flowpipe, as the interval hulls of their step sets, in highway-env's own
pixel transform) drawn over it.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from reach.errors import InvalidInputError
from rta.registry import HEADLINE_AC

__all__ = ["render_episode"]


def _hull_rects(fp: Any, every: int = 2) -> list[tuple[float, float, float, float]]:
    out = []
    for S in fp.step_sets[::every]:
        h = S.interval_hull()
        out.append((float(h.lower[0]), float(h.lower[1]), float(h.upper[0]), float(h.upper[1])))
    return out


_KEY = (
    ("R(s, AC, k dt)", (40, 160, 40)),
    ("AC then backup", (40, 90, 200)),
    ("ORCA-Drive then backup", (200, 120, 30)),
)


def _frame(img: Any, surf: Any, mode: str | None, label: str, with_sets: bool) -> Any:
    """The frame cropped to the road (with a margin), a header with the mode (green AC, red BC)
    and the command with units, and a key of the reachable-set colours."""
    from PIL import Image, ImageDraw

    if surf is not None:  # the road's pixel rows: lanes at y = 0, 4, 8, 12 m, 2 m either side of a centre
        ys = [surf.pos2pix(0.0, y)[1] for y in (-2.0 - 3.0, 14.0 + 3.0)]
        top, bot = max(min(ys), 0), min(max(ys), img.height)
        if bot - top > 20:
            img = img.crop((0, top, img.width, bot))
    out = Image.new("RGB", (img.width, img.height + 32), (255, 255, 255))
    out.paste(img, (0, 16))
    draw = ImageDraw.Draw(out, "RGBA")
    draw.rectangle(
        [0, 0, out.width, 16],
        fill=((30, 130, 30, 230) if mode == "AC" else (170, 30, 30, 230) if mode == "BC" else (40, 40, 40, 230)),
    )
    draw.text((4, 2), label, fill=(255, 255, 255, 255))
    y = out.height - 15
    if with_sets:
        x = 4
        draw.text((x, y), "reachable sets (box hulls):", fill=(0, 0, 0, 255))
        x += 170
        for name, colour in _KEY:
            draw.rectangle([x, y + 2, x + 12, y + 11], fill=colour + (120,), outline=colour + (255,))
            draw.text((x + 16, y), name, fill=(0, 0, 0, 255))
            x += 22 + 7 * len(name)
    else:
        draw.text((4, y), "controller without a monitor: no reachable sets", fill=(0, 0, 0, 255))
    return out


def render_episode(controller: str, seed: int, out: str | Path, *, density: float = 1.5,
                   advanced: str = HEADLINE_AC, horizon_periods: int | None = None, steps: int = 60,
                   scenario: str = "table2", fps: int = 4) -> dict[str, Any]:
    """Render ``steps`` policy steps of one episode to ``out`` (a ``.gif``); returns a summary.
    ``controller``: any name of :func:`rta.registry.parse`, or ``simplex`` (the monitor with
    ``advanced`` as its AC, the headline AC by default); ``horizon_periods`` for a Simplex name
    without ``/k``."""
    # "dummy" makes highway-env switch its viewer off; "offscreen" draws without a display
    if os.environ.get("SDL_VIDEODRIVER") in (None, "dummy"):
        os.environ["SDL_VIDEODRIVER"] = "offscreen"
    from PIL import Image, ImageDraw

    import rta.closed_loop as closed_loop
    from rta.controllers.base import DrivesEnv, Resettable
    from rta.highway import make_env
    from rta.highway.scenarios import scenario_overrides
    from rta.registry import build, parse
    from rta.highway.adapter import sim_surface

    outp = Path(out)
    if outp.suffix.lower() != ".gif":
        raise InvalidInputError(f"render: expected an output file ending in .gif, got {str(outp)!r}")
    if steps < 1:
        raise InvalidInputError(f"render: expected steps >= 1, got {steps}")
    name = f"simplex/{advanced}" if controller == "simplex" else controller
    ctrl = build(parse(name, "render", horizon_periods=horizon_periods), "render")
    env = make_env(density, seed=seed, render_mode="rgb_array",
                   **{"offscreen_rendering": True, "screen_width": 900, "screen_height": 220, "scaling": 5.0,
                      "centering_position": [0.35, 0.5]}, **scenario_overrides(scenario, seed))
    if isinstance(ctrl, Resettable):
        ctrl.reset()
    if isinstance(ctrl, DrivesEnv) and ctrl.drives_env:
        ctrl.attach(env)
    frames: list[Any] = []
    modes: list[str] = []
    crashed = False

    def frame(k: int, world: Any, cmd: tuple[float, float], d: Any) -> None:
        mode = getattr(d, "mode", None)
        source = getattr(d, "source", "") if d is not None else name
        fps_sets = getattr(d, "flowpipes", {}) if d is not None else {}
        img = Image.fromarray(np.asarray(env.render())).convert("RGB")
        draw = ImageDraw.Draw(img, "RGBA")
        surf = sim_surface(env)
        if surf is not None:
            for key, colour in (("ac_horizon", (40, 160, 40, 70)), ("ac_recovery", (40, 90, 200, 50)),
                                ("bc_recovery", (200, 120, 30, 50))):
                fp = fps_sets.get(key)
                if fp is None:
                    continue
                for x0, y0, x1, y1 in _hull_rects(fp):
                    p0, p1 = surf.pos2pix(x0 - 2.5, y0 - 1.0), surf.pos2pix(x1 + 2.5, y1 + 1.0)
                    draw.rectangle([min(p0[0], p1[0]), min(p0[1], p1[1]), max(p0[0], p1[0]), max(p0[1], p1[1])],
                                   outline=colour[:3] + (160,), fill=colour)
        m = getattr(mode, "value", None)
        label = (f"t={world.time_s:5.1f} s  {m or name}  [{source}]  v={world.ego.speed_mps:4.1f} m/s  "
                 f"accel {cmd[0]:+.1f} m/s^2  steering {cmd[1]:+.3f} rad")
        img = _frame(img, surf, m, label, bool(fps_sets))
        frames.append(img)
        modes.append(m or "")

    for st in closed_loop.run(env, closed_loop.policy(ctrl), steps, before_step=frame):
        crashed = st.collided
    env.close()
    outp.parent.mkdir(parents=True, exist_ok=True)
    frames[0].save(outp, save_all=True, append_images=frames[1:], duration=int(1000 / fps), loop=0)
    return {
        "out": str(outp),
        "frames": len(frames),
        "crashed": crashed,
        "bc_frames": modes.count("BC"),
        "ac_frames": modes.count("AC"),
    }
