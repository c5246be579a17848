"""PNG figures of a run (matplotlib, Agg backend): speeds with theory and shaded sections, slip ratio, spring
compression, the path in 3-D; and the comparison of several runs."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from mpc3_common.interfaces import TRACK_NAMES

from .pipeline import BagResult, module_ends

COLOURS = ("tab:red", "tab:blue", "tab:green")
DPI = 110


def _mean_or_nan(values: list[float]) -> float:
    """Mean of the finite values; NaN (a missing bar) when there are none, without numpy's empty-slice warning."""
    finite = [v for v in values if np.isfinite(v)]
    return float(np.mean(finite)) if finite else math.nan


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt


def _label(track: str) -> str:
    return "track " + track.removeprefix("track_").upper()


def _shade_sections(ax: Any, result: BagResult) -> None:
    """Shade the time spans where the body centre is in a bend, and name every section at the top."""
    t, sec = result.t, result.section
    change = np.flatnonzero(np.diff(sec)) + 1
    starts, ends = np.concatenate([[0], change]), np.concatenate([change, [t.size]])
    sections = result.params.network.sections
    for a, b in zip(starts, ends, strict=True):
        kind = sections[int(sec[a])].kind
        t0, t1 = t[a], t[min(b, t.size - 1)]
        if kind == "bend":
            ax.axvspan(t0, t1, color="0.9", zorder=0)
        ax.text((t0 + t1) / 2, 0.99, f"{int(sec[a])} {kind}", transform=ax.get_xaxis_transform(), ha="center",
                va="top", fontsize=7, color="0.4")


def _save(fig: Any, path: Path) -> Path:
    fig.savefig(path, dpi=DPI)
    _pyplot().close(fig)
    return path


def speeds_figure(result: BagResult, path: Path) -> Path:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10, 4.5), layout="constrained")
    _shade_sections(ax, result)
    for i, track in enumerate(TRACK_NAMES):
        ax.plot(result.t, result.tracks.track_speed[:, i] * 1000, color=COLOURS[i], lw=0.8, label=_label(track))
        ax.plot(result.t, result.theory[:, i] * 1000, color=COLOURS[i], lw=1.2, ls="--")
    ax.plot([], [], color="k", ls="--", label="theory (Kim et al.)")
    ax.set(xlabel="time (s)", ylabel="track speed (mm/s)", title=f"{result.name}: track speeds")
    ax.legend(loc="lower right", fontsize=8)
    return _save(fig, path)


def slip_figure(result: BagResult, path: Path) -> Path:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10, 3.5), layout="constrained")
    _shade_sections(ax, result)
    for i, track in enumerate(TRACK_NAMES):
        ax.plot(result.t, result.tracks.slip[:, i], color=COLOURS[i], lw=0.8, label=_label(track))
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set(xlabel="time (s)", ylabel="slip ratio (+ slip, - drag)", title=f"{result.name}: slip ratio")
    ax.legend(loc="upper right", fontsize=8)
    return _save(fig, path)


def compression_figure(result: BagResult, path: Path) -> Path:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10, 3.5), layout="constrained")
    _shade_sections(ax, result)
    for i, track in enumerate(TRACK_NAMES):
        ax.plot(result.t, result.data.compression[:, i] * 1000, color=COLOURS[i], lw=0.8,
                label="module " + track.removeprefix("track_").upper())
    ax.set(xlabel="time (s)", ylabel="spring compression (mm)", title=f"{result.name}: module compression")
    ax.legend(loc="upper right", fontsize=8)
    return _save(fig, path)


def path_figure(result: BagResult, path: Path) -> Path:
    plt = _pyplot()
    network = result.params.network
    centre = network.positions(network.sample(0.01))
    body = result.data.position
    fig = plt.figure(figsize=(7, 6), layout="constrained")
    ax = fig.add_subplot(projection="3d")
    ax.plot(centre[:, 0], centre[:, 1], centre[:, 2], color="0.5", lw=1.0, ls="--", label="pipe centreline")
    ax.plot(body[:, 0], body[:, 1], body[:, 2], color="tab:purple", lw=1.5, label="robot body")
    pts = np.vstack([centre, body[np.all(np.isfinite(body), axis=1)]])
    mid, half = (pts.max(0) + pts.min(0)) / 2, float(np.max(pts.max(0) - pts.min(0))) / 2 + network.inner_radius
    ax.set(xlim=(mid[0] - half, mid[0] + half), ylim=(mid[1] - half, mid[1] + half),
           zlim=(mid[2] - half, mid[2] + half), xlabel="x (m)", ylabel="y (m)", zlabel="z (m)",
           title=f"{result.name}: path")
    ax.legend(fontsize=8)
    return _save(fig, path)


def travel_figure(result: BagResult, path: Path) -> Path:
    """The modules' front and rear compression and their tilt against arc length, each wall feature's window
    shaded and named: the asymmetric compression at a glance."""
    plt = _pyplot()
    front, rear = module_ends(result.data, result.params)
    s = result.data.s
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True, layout="constrained")
    for ax in (top, bottom):
        for c in result.crossings:
            ax.axvspan(c.s_from, c.s_to, color="0.88", zorder=0)
    for c in result.crossings:
        top.text((c.s_from + c.s_to) / 2, 0.99, c.label.split(" at s =")[0], transform=top.get_xaxis_transform(),
                 ha="center", va="top", fontsize=7, color="0.35", rotation=90)
    for i, track in enumerate(TRACK_NAMES):
        name = "module " + track.removeprefix("track_").upper()
        top.plot(s, front[:, i] * 1000, color=COLOURS[i], lw=0.9, label=f"{name} front")
        top.plot(s, rear[:, i] * 1000, color=COLOURS[i], lw=0.9, ls="--", label=f"{name} rear")
        bottom.plot(s, np.degrees(result.data.tilt[:, i]), color=COLOURS[i], lw=0.9, label=name)
    top.set(ylabel="end compression (mm)", title=f"{result.name}: the modules over the wall features "
                                                 "(shaded: a roller on the feature)")
    bottom.set(xlabel="arc length of the body centre s (m)", ylabel="tilt (deg, + front out)")
    top.legend(loc="upper right", fontsize=7, ncol=3)
    bottom.legend(loc="upper right", fontsize=7)
    return _save(fig, path)


def bag_figures(result: BagResult, out_dir: Path) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    files = [speeds_figure(result, out_dir / "speeds.png"), slip_figure(result, out_dir / "slip.png"),
             compression_figure(result, out_dir / "compression.png"), path_figure(result, out_dir / "path3d.png")]
    if result.crossings:
        files.append(travel_figure(result, out_dir / "travel.png"))
    return files


def comparison_figures(results: Sequence[BagResult], rows: Sequence[dict[str, Any]], out_dir: Path) -> list[Path]:
    """comparison_speeds.png (group mean speed per track vs theory) and comparison_slip.png (APE, friction work)."""
    plt = _pyplot()
    out_dir.mkdir(parents=True, exist_ok=True)
    names = [r.name for r in results]
    groups = ("straights", "bends")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4), layout="constrained", sharey=True)
    width = 0.8 / 3
    x = np.arange(len(names))
    for ax, group in zip(axes, groups, strict=True):
        for i, track in enumerate(TRACK_NAMES):
            sel = {r["bag"]: r for r in rows if r["group"] == group and r["track"] == track}
            sim = [sel[n]["sim_mean_mps"] * 1000 if n in sel else np.nan for n in names]
            th = [sel[n]["theory_mps"] * 1000 if n in sel else np.nan for n in names]
            ax.bar(x + (i - 1) * width, sim, width, color=COLOURS[i], label=_label(track))
            ax.scatter(x + (i - 1) * width, th, color="k", marker="_", s=200, zorder=3)
        ax.set_xticks(x, names, rotation=20, ha="right", fontsize=7)
        ax.set(title=f"{group}: mean track speed (theory: black)", ylabel="mm/s")
    axes[0].legend(fontsize=8)
    files = [_save(fig, out_dir / "comparison_speeds.png")]

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
    for j, group in enumerate(groups):
        ape = [_mean_or_nan([r["ape_pct"] for r in rows if r["bag"] == n and r["group"] == group]) for n in names]
        work = [np.nansum([r["friction_work_j"] for r in rows if r["bag"] == n and r["group"] == group])
                for n in names]
        axes[0].bar(x + (j - 0.5) * 0.4, ape, 0.4, label=group)
        axes[1].bar(x + (j - 0.5) * 0.4, work, 0.4, label=group)
    axes[0].set(title="APE of the mean speeds (mean over tracks)", ylabel="%")
    axes[1].set(title="friction work (all tracks)", ylabel="J")
    for ax in axes:
        ax.set_xticks(x, names, rotation=20, ha="right", fontsize=7)
        ax.legend(fontsize=8)
    files.append(_save(fig, out_dir / "comparison_slip.png"))
    return files
