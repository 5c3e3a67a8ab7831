"""Plots of a run: convergence (max |e| and RMS per trial, like the paper's
Fig. 7) and tracking (reference vs tip angle for selected trials, Fig. 6)."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..signals import SETTLED_AFTER_S



@dataclass(frozen=True)
class Margins:
    """Fixed space around and between a figure's axes, inches: for the figures
    every run draws, whose labels are known, instead of a layout engine that
    measures every tick label's text to find nearly the same numbers (half
    the cost of drawing them)."""
    left: float = 0.8
    right: float = 0.2
    bottom: float = 0.5
    top: float = 0.35
    between_columns: float = 0.85
    between_rows: float = 0.15


def subplots(*args, margins: Margins | None = None, **kwargs):
    """A figure and its axes, as ``pyplot.subplots`` gives them, without
    pyplot (no global figure state; importing matplotlib.figure and the Agg
    backend costs about what importing pyplot does): the figure draws on the
    Agg canvas when it is saved. With ``margins`` its axes sit
    at those fixed distances; without, it lays itself out at the draw
    (``layout="tight"``, once, wherever it is drawn)."""
    from matplotlib.figure import Figure
    figure_keys = ("figsize",)
    fig = Figure(layout=None if margins else "tight", **{k: kwargs.pop(k) for k in figure_keys if k in kwargs})
    axes = fig.subplots(*args, **kwargs)
    if margins:
        width, height = fig.get_size_inches()
        rows, columns = (args + (1, 1))[:2]
        axis_width = (width - margins.left - margins.right - (columns - 1) * margins.between_columns) / columns
        axis_height = (height - margins.bottom - margins.top - (rows - 1) * margins.between_rows) / rows
        fig.subplots_adjust(left=margins.left / width, right=1 - margins.right / width,
                            bottom=margins.bottom / height, top=1 - margins.top / height,
                            wspace=margins.between_columns / axis_width, hspace=margins.between_rows / axis_height)
    return fig, axes


def plain_log_labels(ax) -> None:
    """Label a log-scaled y axis as matplotlib chooses to, in plain numbers
    ("0.3", "1e-05") rather than typeset powers of ten, which cost a
    mathtext parse per label."""
    from matplotlib.ticker import LogFormatter

    class PlainLogFormatter(LogFormatter):
        def __call__(self, x, pos=None):
            return f"{x:g}" if super().__call__(x, pos) else ""

    ax.yaxis.set_major_formatter(PlainLogFormatter())
    ax.yaxis.set_minor_formatter(PlainLogFormatter(labelOnlyBase=False))


def save(fig, path: Path) -> None:
    """Write a figure as PNG (the same size and resolution everywhere)."""
    fig.savefig(path, dpi=110)


def _no_data(title: str):
    """A figure that says "no data", where there is nothing to plot."""
    fig, ax = subplots(figsize=(7.5, 4.5))
    ax.text(0.5, 0.5, "no data", ha="center", va="center", fontsize=16, transform=ax.transAxes)
    ax.set_title(title)
    ax.set_axis_off()
    return fig


def with_unit(label: str, unit: str) -> str:
    return f"{label} / {unit}" if unit else label


def convergence_figure(runs: dict, unit: str = "", settled_after_s: float = SETTLED_AFTER_S):
    """Max |e| and RMS error per trial, a matplotlib ``Figure``: ``runs``
    maps a law name to its list of TrialMetrics; ``unit`` is the tracked
    outputs' unit (their errors are pooled over all of them);
    ``settled_after_s`` (s) is where the dotted settled RMS starts."""
    fig, (ax1, ax2) = subplots(1, 2, figsize=(11, 4.2), margins=Margins())
    for name, metrics in runs.items():
        trials = [m.trial + 1 for m in metrics]
        ax1.semilogy(trials, [m.max_abs_error for m in metrics], marker="o", ms=3, label=name)
        ax2.semilogy(trials, [m.rms_error for m in metrics], marker="o", ms=3, label=name)
        ax2.semilogy(trials, [m.rms_error_settled for m in metrics], ls=":", color=ax2.lines[-1].get_color())
    ax1.set_title("max |e| per trial")
    ax2.set_title(f"RMS error per trial (dotted: after the first {settled_after_s:g} s)")
    for ax in (ax1, ax2):
        ax.set_xlabel("trial")
        ax.set_ylabel(with_unit("tracking error", unit))
        ax.grid(True, which="both", alpha=0.3)
        plain_log_labels(ax)
    ax1.legend(fontsize=8)
    return fig


def plot_tracking(folder, trials: list[int], path: Path, units: dict[str, str]) -> None:
    """Reference and tracked outputs, and their errors, for the first, a
    middle and the last trial of the run folder ``folder``; ``units`` maps
    each tracked output to its unit."""
    picks = sorted({trials[0], trials[len(trials) // 2], trials[-1]}) if trials else []
    names = list(units)
    fig, axes = subplots(2, len(names), sharex=True, figsize=(9 if len(names) == 1 else 5 * len(names), 6),
                          squeeze=False, margins=Margins(top=0.15))
    z = None
    for i in picks:
        z = folder.load_trial(i)
        for j, name in enumerate(names):
            axes[0][j].plot(z["time"], z["y"][:, j], label=f"{name}, trial {i + 1}")
            axes[1][j].plot(z["time"], z["reference"][:, j] - z["y"][:, j], label=f"trial {i + 1}")
    for j, name in enumerate(names):
        if z is not None:
            axes[0][j].plot(z["time"], z["reference"][:, j], "k--", lw=1, label="reference")
        axes[0][j].set_ylabel(with_unit(name, units[name]))
        axes[1][j].set_ylabel(with_unit(f"error of {name}", units[name]))
        axes[1][j].set_xlabel("time / s")
        for ax in (axes[0][j], axes[1][j]):
            ax.grid(True, alpha=0.3)
            ax.legend(fontsize=8)
    save(fig, path)


def save_run_figures(folder, history, label: str, units: dict[str, str]) -> None:
    """A run folder's two figures, ``convergence.png`` (``history``, a
    ``RunHistory``, drawn as ``label``) and ``tracking.png`` (the tracked
    outputs ``units`` names, with their units, for its first, middle and
    last trial), into ``folder`` (a ``RunFolder``)."""
    save(history.plot(label), folder.path / "convergence.png")
    plot_tracking(folder, [m.trial for m in history], folder.path / "tracking.png", units)


def sweep_figure(rows: list[dict]):
    """Robustness: final RMS against the first swept plant parameter (else
    the first swept key), one line per law and setting of the other keys;
    ``rows`` are the finished points of a sweep's ``results.csv`` (a figure
    that says "no data" without any)."""
    if not rows:
        return _no_data("sweep: no finished point")
    keys = sorted({k for r in rows for k in json.loads(r["settings"])})
    x_key = next((k for k in keys if k.startswith("plant.")), keys[0] if keys else None)
    lines: dict[str, list[tuple[float, float]]] = {}
    for r in rows:
        settings = json.loads(r["settings"])
        x = float(settings.pop(x_key)) if x_key in settings else 0.0
        label = r["law"] + "".join(f", {k.split('.')[-1]} = {v:g}" for k, v in sorted(settings.items()))
        lines.setdefault(label, []).append((x, float(r["rms_final"])))
    fig, ax = subplots(figsize=(7.5, 4.5))
    for label, points in sorted(lines.items()):
        points.sort()
        ax.semilogy([p[0] for p in points], [p[1] for p in points], marker="o", ms=4, label=label)
    ax.set_xlabel(x_key.split(".")[-1] if x_key else "point")
    ax.set_ylabel("final RMS error")
    ax.set_title("sweep: final error of every finished point")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def heatmap_figure(rows: list[dict]):
    """Final RMS over the first two swept keys, one panel per law (the mean
    over any other keys), from the finished points ``rows``; None with fewer
    than two swept keys (a figure that says "no data" without any row)."""
    if not rows:
        return _no_data("sweep: no finished point")
    keys = sorted({k for r in rows for k in json.loads(r["settings"])})
    if len(keys) < 2:
        return None
    kx, ky = keys[0], keys[1]
    laws = sorted({r["law"] for r in rows})
    xs = sorted({float(json.loads(r["settings"])[kx]) for r in rows})
    ys = sorted({float(json.loads(r["settings"])[ky]) for r in rows})
    finals = [float(r["rms_final"]) for r in rows]
    fig, axes = subplots(1, len(laws), figsize=(4.2 * len(laws), 3.8), squeeze=False)
    for ax, law in zip(axes[0], laws):  # one colour scale for all panels
        grid = np.full((len(ys), len(xs)), np.nan)
        cells: dict[tuple[int, int], list[float]] = {}
        for r in rows:
            if r["law"] == law:
                s = json.loads(r["settings"])
                cells.setdefault((ys.index(float(s[ky])), xs.index(float(s[kx]))), []).append(float(r["rms_final"]))
        for (i, j), values in cells.items():
            grid[i, j] = np.mean(values)
        image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", vmin=min(finals), vmax=max(finals))
        ax.set_xticks(range(len(xs)), [f"{x:g}" for x in xs])
        ax.set_yticks(range(len(ys)), [f"{y:g}" for y in ys])
        ax.set_xlabel(kx.split(".")[-1])
        ax.set_ylabel(ky.split(".")[-1])
        ax.set_title(law)
        fig.colorbar(image, ax=ax, label="final RMS")
    return fig
