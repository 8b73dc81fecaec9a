"""Matplotlib drawings of flowpipes (imported lazily; matplotlib is needed only here)."""

from __future__ import annotations

from typing import Any

import numpy as np

from reach.solve.bicycle_reach import Flowpipe

__all__ = ["plot_flowpipe_xy"]


def plot_flowpipe_xy(ax: Any, fp: Flowpipe, trajectories: np.ndarray | None = None, *, every: int = 1) -> Any:
    """Draw the (x, y) projection of every ``every``-th step set of ``fp`` on ``ax`` and, when
    given, sampled trajectories (shape ``(n, K+1, 4)``) over them. Returns ``ax``."""
    from matplotlib.patches import Polygon as MplPolygon

    K = len(fp.step_sets)
    cmap = __import__("matplotlib").colormaps["viridis"]
    for j in range(0, K, every):
        V = fp.step_sets[j].polygon_vertices((0, 1))
        if V.shape[0] >= 3:
            ax.add_patch(MplPolygon(V, closed=True, facecolor=cmap(j / max(K - 1, 1)), alpha=0.25,
                                    edgecolor=cmap(j / max(K - 1, 1)), linewidth=0.8))
    if trajectories is not None:
        for tr in trajectories:
            ax.plot(tr[:, 0], tr[:, 1], color="k", linewidth=0.3, alpha=0.4)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    return ax
