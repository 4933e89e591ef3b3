"""`fs-reach show`: the safe set's boundary, as in the paper's figures.

Left: a 3-D view of the V = 0 boundary: the boundary gap g*(rel_speed,
ego_speed) (the gap above which V > 0, found column by column on the grid
with linear interpolation) drawn as a surface, with V = 0 contour lines of
slices at many ego speeds stacked on it (no marching cubes needed).
Right: 2-D slices in the (rel_speed, gap) plane at ego speeds 5, 10, 15,
20, 25 and 30 m/s: safe region shaded, V = 0 boundary in yellow, and the
driving-data states within +-2.5 m/s of the slice speed when given.
With a certificate (`fs-reach certify --write`), a row below adds the same
slices of the certified invariant set W (offline_reach/show/certificate.py);
without one the figure is the HJ view alone.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Sequence, cast

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from fs_ecu.model.certificate import Certificate  # noqa: E402
from fs_ecu.model.table import SafetyTable  # noqa: E402
from fs_ecu.plots import save_figure as write_figure  # noqa: E402

from offline_reach.show.certificate import draw_w_row  # noqa: E402

if TYPE_CHECKING:
    from mpl_toolkits.mplot3d import Axes3D

__all__ = ["SLICE_SPEEDS", "boundary_gap", "render", "save_figure"]

SLICE_SPEEDS = (5.0, 10.0, 15.0, 20.0, 25.0, 30.0)
DATA_BAND = 2.5  # m/s: data states shown on a slice are within this of its ego speed
HJ_HEIGHT_IN = 8.5  # the HJ view's height (inches); the W row adds W_HEIGHT_IN below it
W_HEIGHT_IN = 5.4


def accel_slice(table: SafetyTable, ego_accel: float) -> SafetyTable:
    """The 3-D view of a 4-D table at one actual acceleration (linear along the accel axis), for the figure.

    Its meta says where it was cut (``slice``) and carries no actuator record: it is a picture, not a
    table for the guard.
    """
    axis = table.ego_accel
    if axis is None:
        return table
    if not (axis[0] <= ego_accel <= axis[-1]):
        raise ValueError(f"--accel {ego_accel:g} is off the table's ego_accel axis [{axis[0]:g}, {axis[-1]:g}] m/s^2")
    m = int(np.clip(np.searchsorted(axis, ego_accel, side="right") - 1, 0, axis.size - 2))
    t = (ego_accel - axis[m]) / (axis[m + 1] - axis[m])
    value = (table.value[..., m] * (1.0 - t) + table.value[..., m + 1] * t).astype(np.float32)
    meta = {k: v for k, v in table.meta.items() if k not in ("actuator", "certificate")}
    meta["slice"] = {"ego_accel": float(ego_accel), "actuator": table.meta.get("actuator")}
    return SafetyTable(table.gap, table.rel_speed, table.ego_speed, value, meta, source=table.source)


def boundary_gap(table: SafetyTable) -> np.ndarray:
    """g*(rel_speed, ego_speed): the smallest gap above which V > 0 along each gap column.

    Linear interpolation between the last unsafe and the first safe node;
    NaN where the column is unsafe up to the top of the grid; gap[0] where it
    is safe throughout.
    """
    v = table.value.astype(np.float64)
    g = table.gap
    safe = v > 0
    # first index from which all higher gaps are safe
    unsafe_above = np.flip(np.logical_or.accumulate(np.flip(~safe, 0), 0), 0)
    first = np.argmin(unsafe_above, axis=0)          # first index where no unsafe node at or above
    all_unsafe = unsafe_above[-1]
    out = np.full(first.shape, np.nan)
    ok = ~all_unsafe
    i1 = first[ok]
    lo = np.maximum(i1 - 1, 0)
    jj, kk = np.nonzero(ok)
    v0, v1 = v[lo, jj, kk], v[i1, jj, kk]
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(i1 > 0, -v0 / (v1 - v0), 0.0)
    out[ok] = g[lo] + np.clip(t, 0.0, 1.0) * (g[i1] - g[lo])
    return out


def _slice(table: SafetyTable, ego: float, n_rel: int = 241, n_gap: int = 321,
           gap_max: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rel = np.linspace(table.rel_speed[0], table.rel_speed[-1], n_rel)
    gap = np.linspace(table.gap[0], table.gap[-1] if gap_max is None else min(gap_max, table.gap[-1]), n_gap)
    R, G = np.meshgrid(rel, gap)
    return R, G, table.interpolate(G, R, np.full_like(R, ego))


def render(table: SafetyTable, data: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
           speeds: Sequence[float] = SLICE_SPEEDS, gap_max: float | None = None, title: str | None = None,
           certificate: Certificate | None = None):
    """The figure (matplotlib Figure); `data` = (gap, rel_speed, ego_speed) arrays to overlay.

    `certificate` (the table's, `SafetyTable.certificate()`): add a row of W slices at `speeds`.
    """
    gstar = boundary_gap(table)
    if gap_max is None:
        finite = gstar[np.isfinite(gstar)]
        top = float(np.nanmax(finite)) if finite.size else float(table.gap[-1])
        gap_max = float(min(table.gap[-1], max(20.0, 1.15 * top)))
    total_in = HJ_HEIGHT_IN + (W_HEIGHT_IN if certificate is not None else 0.0)
    fig = plt.figure(figsize=(17, total_in))
    # the HJ view keeps its layout in its own band at the top: y, h given in its 0..1 coordinates
    band0, band = 1.0 - HJ_HEIGHT_IN / total_in, HJ_HEIGHT_IN / total_in

    def rect(x: float, y: float, w: float, h: float) -> tuple[float, float, float, float]:
        return (x, band0 + y * band, w, h * band)
    crit = table.meta.get("criterion", {})
    name = table.meta.get("controller", {}).get("name", "?")
    fig.suptitle(title or f"Safe set (V > 0) of {name}, {crit.get('kind', '?')} criterion"
                 + (f" (h = {crit.get('h')} s)" if crit.get("kind") == "headway" else "")
                 + f", horizon {float(table.meta.get('horizon_s', float('nan'))):.4g} s  [{Path(table.source).name}]")
    # --- 3-D boundary view
    ax3 = cast("Axes3D", fig.add_axes(rect(0.04, 0.06, 0.38, 0.84), projection="3d"))   # projection="3d" makes one
    R, E = np.meshgrid(table.rel_speed, table.ego_speed, indexing="ij")
    Z = np.clip(gstar, None, gap_max)
    ax3.plot_surface(R, E, np.ma.masked_invalid(Z), color="tab:red", alpha=0.55, linewidth=0,
                     rstride=1, cstride=1, antialiased=True)
    for ego in np.linspace(table.ego_speed[0], table.ego_speed[-1], 15):
        Rs, Gs, Vs = _slice(table, float(ego), 121, 161, gap_max)
        scratch = plt.figure()
        cs = scratch.add_subplot().contour(Rs, Gs, Vs, levels=[0.0])
        for seg in cs.allsegs[0]:
            if len(seg) > 1:
                ax3.plot(seg[:, 0], np.full(len(seg), ego), seg[:, 1], color="k", lw=0.6)
        plt.close(scratch)
    ax3.set_xlabel("rel_speed (m/s)")
    ax3.set_ylabel("ego_speed (m/s)")
    ax3.set_zlabel("gap (m)")
    ax3.set_zlim(table.gap[0], gap_max)
    ax3.view_init(elev=22, azim=-130)
    ax3.set_title("V = 0 boundary (safe set above the surface)")
    # --- 2-D slices
    for n, ego in enumerate(speeds):
        ax = fig.add_axes(rect(0.45 + (n % 3) * 0.185, 0.53 - (n // 3) * 0.45, 0.155, 0.36))
        if not (table.ego_speed[0] <= ego <= table.ego_speed[-1]):
            ax.text(0.5, 0.5, f"ego {ego:g} m/s\noff the grid", ha="center", va="center", transform=ax.transAxes)
            continue
        Rs, Gs, Vs = _slice(table, float(ego), gap_max=gap_max)
        ax.contourf(Rs, Gs, Vs, levels=[0.0, np.inf], colors=["#cfe8cf"])
        ax.contourf(Rs, Gs, Vs, levels=[-np.inf, 0.0], colors=["#f2d0d0"])
        ax.contour(Rs, Gs, Vs, levels=[0.0], colors=["gold"], linewidths=2.0)
        if data is not None:
            dg, dr, de = data
            sel = np.abs(de - ego) <= DATA_BAND
            v = table.interpolate(dg[sel], dr[sel], de[sel])
            inside = v > 0
            ax.scatter(dr[sel][inside], dg[sel][inside], s=4, c="tab:blue", label="data, V > 0")
            ax.scatter(dr[sel][~inside], dg[sel][~inside], s=6, c="tab:red", marker="x", label="data, V <= 0 / off")
            if n == 0:
                ax.legend(loc="upper left", fontsize=7)
        ax.set_xlim(Rs[0, 0], Rs[0, -1])
        ax.set_ylim(Gs[0, 0], gap_max)
        ax.set_title(f"ego speed {ego:g} m/s", fontsize=10)
        ax.set_xlabel("rel_speed (m/s)", fontsize=8)
        ax.set_ylabel("gap (m)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    if certificate is not None:
        w_in = W_HEIGHT_IN / total_in
        draw_w_row(fig, table, certificate, speeds, data, gap_max, bottom=0.12 * w_in, height=0.64 * w_in)
    return fig


def save_figure(table: SafetyTable, path: str | Path, **kwargs) -> Path:
    """Render and write a PNG atomically."""
    path = Path(path)
    fig = render(table, **kwargs)
    write_figure(fig, path, dpi=90)
    return path
