"""The design-atlas figure (``studies.atlas``): the energy landscape over the (k, i1, i0) grid.

Draws only, from the atlas table (``atlas.parquet``: one row per design with ``k``, ``i1``, ``i0``, ``energy_kwh``,
``feasible``, ``simulated``, ``mg1_ratio``, ``mg2_ratio``) and its summary (``atlas.json``: ``best``, ``ridge``,
``marked``). Three panels: the energy above the best over the two single-mode total ratios (MG1: i0·(1+k);
MG2: i0·i1·(1+k)/k), where the flat ridge of equal effective ratios shows; and the lowest energy over i1 in the
(k, i0) plane and over i0 in the (k, i1) plane, where the feasible region and the constraints show. The ridge
(designs within 0.1 % of the best) is outlined and the paper's and the PSO's designs are marked.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

DPI = 150
MARKS = {"paper_primary": ("s", "paper primary"), "paper_optimized": ("D", "paper optimised"),
         "pso": ("*", "our PSO"), "best": ("P", "atlas best")}
REQUIRED = ("k", "i1", "i0", "energy_kwh", "feasible", "simulated", "mg1_ratio", "mg2_ratio")


def draw_atlas(table: pd.DataFrame, summary: dict, path: Path) -> Path:
    """Draw the atlas landscape into a PNG.

    Parameters
    ----------
    table : pandas.DataFrame
        The atlas table (columns :data:`REQUIRED`, energies in kWh).
    summary : dict
        The atlas summary (``best``, ``ridge`` with ``rel_tol``, ``marked``).
    path : Path
        The PNG file to write.

    Returns
    -------
    Path
        ``path``.

    Raises
    ------
    ValueError
        If a required column is missing or no design is feasible.
    """
    missing = [c for c in REQUIRED if c not in table.columns]
    if missing:
        raise ValueError(f"atlas table lacks column(s) {', '.join(missing)}")
    ok = table[table.feasible.astype(bool)]
    if ok.empty:
        raise ValueError("atlas table has no feasible design")
    best = float(summary.get("best", {}).get("energy_kwh") or ok.energy_kwh.min())
    tol = float(summary.get("ridge", {}).get("rel_tol", 1e-3))
    above = 100.0 * (ok.energy_kwh.to_numpy() / best - 1.0)
    top = float(np.clip(np.nanpercentile(above, 95), 10 * tol * 100, 20.0))
    norm = Normalize(0.0, top)
    ridge = above <= 100.0 * tol

    fig = Figure(figsize=(13.5, 4.4), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 3)
    ax = axes[0]
    rest = table[table.simulated.astype(bool) & ~table.feasible.astype(bool)]
    ax.scatter(rest.mg1_ratio, rest.mg2_ratio, s=3, c="#CCCCCC", marker=".", linewidths=0,
               label="misses the trace", rasterized=True)
    order = np.argsort(-above)  # the lowest energies on top
    sc = ax.scatter(ok.mg1_ratio.to_numpy()[order], ok.mg2_ratio.to_numpy()[order], c=above[order], s=5,
                    cmap="viridis", norm=norm, linewidths=0, rasterized=True)
    ax.scatter(ok.mg1_ratio[ridge], ok.mg2_ratio[ridge], s=14, facecolors="none", edgecolors="k", linewidths=0.5,
               label=f"ridge (within {100 * tol:g} %)")
    lo, hi = float(ok.mg2_ratio.min()), float(ok.mg2_ratio.max())
    marked = [d["mg2_ratio"] for d in (summary.get("marked") or {}).values() if d.get("mg2_ratio") is not None]
    span = max(hi - lo, 1e-6)
    ax.set_ylim(min([lo - 0.6 * span, *marked]) - 0.05 * span, hi + 0.1 * span)  # the feasible band and the marks
    ax.set_xlabel(r"MG1-mode total ratio $i_0(1+k)$")
    ax.set_ylabel(r"MG2-mode total ratio $i_0 i_1 (1+k)/k$")
    ax.set_title("energy over the single-mode ratios")
    _marks(ax, summary, "mg1_ratio", "mg2_ratio")
    ax.legend(fontsize=6, loc="best", markerscale=1.5)

    for ax, (x, y, over) in zip(axes[1:], (("k", "i0", "i1"), ("k", "i1", "i0")), strict=True):
        _plane(ax, table, x, y, over, best, norm)
        _marks(ax, summary, x, y)
        ax.set_xlabel({"k": "$k$"}[x])
        ax.set_ylabel({"i0": "$i_0$", "i1": "$i_1$"}[y])
        ax.set_title(f"lowest energy over ${over[0]}_{over[1]}$ (grey: infeasible)")
    fig.colorbar(sc, ax=axes, shrink=0.9, label=f"energy above the best ({best:.4f} kWh), %", extend="max")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=DPI)
    return path


def _plane(ax, table: pd.DataFrame, x: str, y: str, over: str, best: float, norm: Normalize) -> None:
    """Lowest feasible energy over ``over`` on the (x, y) grid; grey where no design of the cell is feasible."""
    xs, ys = np.unique(table[x].to_numpy()), np.unique(table[y].to_numpy())
    energy = np.where(table.feasible.astype(bool), table.energy_kwh.to_numpy(), np.nan)
    frame = pd.DataFrame({x: table[x].to_numpy(), y: table[y].to_numpy(), "e": energy})
    low = frame.groupby([x, y])["e"].min().unstack(y).reindex(index=xs, columns=ys)
    grid = 100.0 * (low.to_numpy().T / best - 1.0)
    ax.set_facecolor("#DDDDDD")
    if xs.size > 1 and ys.size > 1:
        ax.pcolormesh(xs, ys, np.ma.masked_invalid(grid), cmap="viridis", norm=norm, shading="nearest")
    else:
        gx, gy = np.meshgrid(xs, ys)
        ax.scatter(gx.ravel(), gy.ravel(), c=grid.ravel(), cmap="viridis", norm=norm)


def _marks(ax, summary: dict, x: str, y: str) -> None:
    designs = dict(summary.get("marked") or {})
    if summary.get("best"):
        b = summary["best"]
        designs["best"] = b | {"mg1_ratio": b["i0"] * (1 + b["k"]),
                               "mg2_ratio": b["i0"] * b["i1"] * (1 + b["k"]) / b["k"]}
    for label, d in designs.items():
        if x not in d or y not in d or d[x] is None or d[y] is None:
            continue
        marker, text = MARKS.get(label, ("o", label))
        ax.scatter([d[x]], [d[y]], marker=marker, s=70 if marker == "*" else 40, c="w", edgecolors="r",
                   linewidths=1.0, zorder=5, label=text)
        ax.annotate(text, (d[x], d[y]), textcoords="offset points", xytext=(5, 4), fontsize=6, color="r")
