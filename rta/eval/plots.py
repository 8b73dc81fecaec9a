"""The campaign report's plots: the Table I bars per density and the minimum footprint gap
per episode (``table1_bars.png``, ``min_gap.png``)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

__all__ = ["plots"]


def plots(out: Path, report: dict[str, Any]) -> None:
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
