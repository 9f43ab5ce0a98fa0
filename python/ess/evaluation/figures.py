"""Figures of the per-object results: pose errors on the plan (Figs. 4.3 / 4.7 / 4.19), as a
scatter with border lines (Figs. 4.4 / 4.8), and over the number of scans (Figs. 4.18, 4.20)."""

from __future__ import annotations

import numpy as np

from ess.fileio import atomic_path

_AXES = (("dx", "pos x", 1.0, "m"), ("dy", "pos y", 1.0, "m"), ("dz", "pos z", 1.0, "m"),
         ("droll", "roll", 180 / np.pi, "°"), ("dpitch", "pitch", 180 / np.pi, "°"),
         ("dyaw", "yaw", 180 / np.pi, "°"))


def _save(fig, path_png) -> None:
    with atomic_path(path_png) as tmp:
        fig.savefig(tmp, format="png")


def plot_errors_on_plan(xy: np.ndarray, errors: np.ndarray, shifted: np.ndarray,
                        evaluable: np.ndarray, path_png, limit_m: float = 0.02,
                        limit_deg: float = 1.0, title: str = "") -> None:
    """Objects on the x-y plan coloured by their error per coordinate; squares: truly shifted,
    circles: the rest, grey crosses: not evaluable. Colours saturate at ±limit."""
    from matplotlib.colors import Normalize
    from matplotlib.figure import Figure

    fig = Figure(figsize=(13.0, 7.5), dpi=100, layout="constrained")
    axes = fig.subplots(2, 3, sharex=True, sharey=True)
    for i, (ax, (_, label, scale, unit)) in enumerate(zip(axes.ravel(), _AXES)):
        lim = limit_m if unit == "m" else limit_deg
        norm = Normalize(-lim, lim)
        values = errors[:, i] * scale
        for marker, mask in (("o", ~shifted & evaluable), ("s", shifted & evaluable)):
            sc = ax.scatter(xy[mask, 0], xy[mask, 1], c=values[mask], cmap="coolwarm",
                            norm=norm, marker=marker, s=28, edgecolors="k", linewidths=0.3)
        ax.scatter(xy[~evaluable, 0], xy[~evaluable, 1], marker="x", color="0.6", s=18)
        fig.colorbar(sc, ax=ax, label=f"error [{unit}]", shrink=0.85)
        ax.set_title(label)
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.2)
    for ax in axes[1]:
        ax.set_xlabel("X position [m]")
    for ax in axes[:, 0]:
        ax.set_ylabel("Y position [m]")
    fig.suptitle(title or "Estimated object pose errors (□ shifted, ○ not, × not evaluable)")
    _save(fig, path_png)


def plot_error_scatter(errors: np.ndarray, shifted: np.ndarray, evaluable: np.ndarray,
                       path_png, borders=((0.01, "tab:green"), (0.02, "tab:red")),
                       title: str = "") -> None:
    """Position error of each evaluable object (x, y, z) with ±border lines; orange: truly
    shifted objects."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(11.0, 4.0), dpi=100, layout="constrained")
    axes = fig.subplots(1, 3, sharey=True)
    index = np.arange(len(errors))
    for i, ax in enumerate(axes):
        for mask, color, label in ((~shifted & evaluable, "tab:blue", "not shifted"),
                                   (shifted & evaluable, "tab:orange", "shifted")):
            ax.scatter(index[mask], errors[mask, i], s=10, color=color, label=label)
        for b, color in borders:
            for sign in (-1, 1):
                ax.axhline(sign * b, color=color, lw=1.0, ls="--")
        ax.set_title(_AXES[i][1])
        ax.set_xlabel("object (row of objects.csv)")
        ax.grid(True, alpha=0.3)
    axes[0].set_ylabel("error [m]")
    axes[0].legend(fontsize="small")
    finite = errors[evaluable, :3]
    if finite.size:
        span = max(0.03, float(np.nanpercentile(np.abs(finite), 98)) * 1.2)
        axes[0].set_ylim(-span, span)
    fig.suptitle(title or "Object position deviation (dashed: ±0.01 m green, ±0.02 m red)")
    _save(fig, path_png)


def plot_after(after: list[dict], path_png, title: str = "") -> None:
    """Over the number of scans: accuracy per threshold (Fig. 4.20) and the 10/25/50/75/90th
    percentiles of the x, y, z errors (Fig. 4.18)."""
    from matplotlib.figure import Figure

    ks = [a["scans"] for a in after]
    fig = Figure(figsize=(12.0, 7.0), dpi=100, layout="constrained")
    grid = fig.add_gridspec(2, 3)
    acc = fig.add_subplot(grid[0, :])
    thresholds = list(after[0]["classification"]["none"]) if after else []
    for t in thresholds:
        acc.plot(ks, [a["classification"]["none"][t]["accuracy"] for a in after], marker="o",
                 label=f"threshold {t} m")
    acc.set_ylabel("accuracy")
    acc.set_xlabel("number of scans")
    acc.set_ylim(0.0, 1.02)
    acc.grid(True, alpha=0.3)
    acc.legend(fontsize="small")
    for i, axis in enumerate(("dx", "dy", "dz")):
        ax = fig.add_subplot(grid[1, i])
        pct = [a["pose_error_percentiles"].get(axis, {}) for a in after]
        for lo, hi, style in (("p10", "p90", ":"), ("p25", "p75", "--")):
            for key in (lo, hi):
                ax.plot(ks, [p.get(key, np.nan) for p in pct], ls=style, color="tab:blue")
        ax.plot(ks, [p.get("p50", np.nan) for p in pct], color="tab:blue", label="median")
        ax.set_title(f"pos {axis[1]}")
        ax.set_xlabel("number of scans")
        ax.grid(True, alpha=0.3)
    fig.suptitle(title or "Shifted-object detection and alignment error after k scans")
    _save(fig, path_png)
