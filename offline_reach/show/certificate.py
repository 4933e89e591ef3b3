"""`fs-reach show`'s certificate panels: slices of the certified invariant set W (docs/certify.md).

Why a row of its own: the HJ slices above it show the continuous-time safe set V > 0; W is what
the sampled, delayed, noisy ECU can *keep*, cell by cell. Drawing both on the same (rel_speed, gap)
planes and the same gap range shows where they part: the HJ boundary V = 0 is drawn on the W
cells, and cells inside V > 0 but outside W are where the certificate is more cautious than HJ.

A slice at ego speed e is one layer of the certificate's cells: the layer k whose ego interval
[ego_k, ego_k+1] holds e, a state on a shared face going to the lower cell (the rule of
``CertifyResult.cell_index``). Each cell is drawn in one of three classes from the mask
(bit0 FS allowed, bit1 in W): FS allowed (in W, the FollowerStopper keeps W), fallback only (in W,
only the fallback keeps it), outside W. The HJ contour is taken at the layer's centre speed, where
``CertifyResult.coverage`` tests V; the drive states within DATA_BAND of e are marked by the
class of their own cell (so a point may sit in another layer than the one shaded).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from fs_ecu.model.certificate import BIT_FS, BIT_W, Certificate
from fs_ecu.model.table import SafetyTable

__all__ = ["OUTSIDE", "FALLBACK_ONLY", "FS_ALLOWED", "CLASS_COLOURS", "WSlice", "cell_classes", "layer_of",
           "w_slice", "draw_w_slice", "draw_w_row"]

OUTSIDE, FALLBACK_ONLY, FS_ALLOWED = 0, 1, 2
CLASS_COLOURS = ("#eeeeee", "#f5a623", "#7fc97f")   # outside W, fallback only, FS allowed
CLASS_LABELS = ("outside W", "W, fallback only", "W, FS allowed")
DATA_BAND = 2.5  # m/s, as the HJ slices (offline_reach.show.figure.DATA_BAND)


def _classes_of_mask(mask: np.ndarray) -> np.ndarray:
    in_w = (mask & BIT_W) > 0
    fs = in_w & ((mask & BIT_FS) > 0)
    return np.where(fs, FS_ALLOWED, np.where(in_w, FALLBACK_ONLY, OUTSIDE)).astype(np.int8)


def layer_of(cert: Certificate, ego: float) -> int | None:
    """The ego layer of cells holding `ego` (lower cell on a shared face); None off the grid."""
    ea = np.asarray(cert.ego_speed)
    if not (ea[0] <= ego <= ea[-1]):
        return None
    return int(np.clip(np.searchsorted(ea, ego, side="left") - 1, 0, ea.size - 2))


def cell_classes(cert: Certificate, gap: Any, rel: Any, ego: Any) -> np.ndarray:
    """The class (OUTSIDE / FALLBACK_ONLY / FS_ALLOWED) of the cell holding each state; OUTSIDE off the grid."""
    pts = np.broadcast_arrays(np.asarray(gap, float), np.asarray(rel, float), np.asarray(ego, float))
    inside = np.ones(pts[0].shape, bool)
    idx = []
    for axis, x in zip((cert.gap, cert.rel_speed, cert.ego_speed), pts):
        a = np.asarray(axis)
        inside &= (x >= a[0]) & (x <= a[-1])
        idx.append(np.clip(np.searchsorted(a, x, side="left") - 1, 0, a.size - 2))
    cls = _classes_of_mask(cert.mask[idx[0], idx[1], idx[2]])
    return np.where(inside, cls, OUTSIDE).astype(np.int8)


def _centre_values(table: SafetyTable, cert: Certificate, k: int) -> np.ndarray:
    """V at the centres of layer k's cells: the 8-corner mean on the table's own grid (the figure
    of CertifyResult.coverage), trilinear interpolation on another grid."""
    ga, ra, ea = (np.asarray(a) for a in (cert.gap, cert.rel_speed, cert.ego_speed))
    if all(np.array_equal(a, b) for a, b in ((table.gap, ga), (table.rel_speed, ra), (table.ego_speed, ea))):
        v = table.value.astype(np.float64)
        return np.asarray(0.125 * sum(v[a:v.shape[0] - 1 + a, b:v.shape[1] - 1 + b, k + c]
                                      for a in (0, 1) for b in (0, 1) for c in (0, 1)))
    G, R = np.meshgrid(0.5 * (ga[:-1] + ga[1:]), 0.5 * (ra[:-1] + ra[1:]), indexing="ij")
    return table.interpolate(G, R, np.full_like(G, 0.5 * (ea[k] + ea[k + 1])))


@dataclass(frozen=True)
class WSlice:
    """One ego layer of the certificate: the cells' classes and how they sit against the HJ set."""

    ego: float                  # the requested slice speed
    layer: int                  # k: cells with ego in [ego_lo, ego_hi]
    ego_lo: float
    ego_hi: float
    gap_edges: np.ndarray       # (n_gap_cells + 1,)
    rel_edges: np.ndarray       # (n_rel_cells + 1,)
    classes: np.ndarray         # int8 (n_gap_cells, n_rel_cells): OUTSIDE / FALLBACK_ONLY / FS_ALLOWED
    hj_safe: np.ndarray         # bool, same shape: V > 0 at the cell's centre

    @property
    def ego_centre(self) -> float:
        return 0.5 * (self.ego_lo + self.ego_hi)

    def counts(self) -> dict[str, int]:
        """Cells per class and the HJ-safe cells (all of this layer, on the grid)."""
        c = self.classes
        return {"fs_allowed": int((c == FS_ALLOWED).sum()), "fallback_only": int((c == FALLBACK_ONLY).sum()),
                "outside": int((c == OUTSIDE).sum()), "hj_cells": int(self.hj_safe.sum()),
                "hj_in_W": int((self.hj_safe & (c != OUTSIDE)).sum()),
                "hj_fs_allowed": int((self.hj_safe & (c == FS_ALLOWED)).sum())}


def w_slice(table: SafetyTable, cert: Certificate, ego: float) -> WSlice | None:
    """The certificate's layer at `ego` (None off its ego axis)."""
    k = layer_of(cert, ego)
    if k is None:
        return None
    ea = cert.ego_speed
    return WSlice(float(ego), k, float(ea[k]), float(ea[k + 1]), np.asarray(cert.gap, float),
                  np.asarray(cert.rel_speed, float), _classes_of_mask(cert.mask[:, :, k]),
                  _centre_values(table, cert, k) > 0.0)


def _legend_handles(with_data: bool) -> list:
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    handles: list = [Patch(facecolor=CLASS_COLOURS[c], edgecolor="0.6", label=CLASS_LABELS[c])
                     for c in (FS_ALLOWED, FALLBACK_ONLY, OUTSIDE)]
    handles.append(Line2D([], [], color="k", lw=1.6, label="HJ V = 0"))
    if with_data:
        handles += [Line2D([], [], ls="", marker="o", ms=3, color="tab:blue", label="data, cell FS allowed"),
                    Line2D([], [], ls="", marker="^", ms=4, color="tab:purple", label="data, cell fallback only"),
                    Line2D([], [], ls="", marker="x", ms=4, color="tab:red", label="data, cell outside W")]
    return handles


def draw_w_slice(ax: Any, table: SafetyTable, cert: Certificate, ego: float,
                 data: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
                 gap_max: float | None = None, legend: bool = False) -> WSlice | None:
    """Shade layer `ego` of W on `ax`, draw the HJ boundary over it and the data; returns the slice."""
    from matplotlib.colors import BoundaryNorm, ListedColormap
    s = w_slice(table, cert, ego)
    if s is None:
        ax.text(0.5, 0.5, f"ego {ego:g} m/s\noff the certificate's grid", ha="center", va="center",
                transform=ax.transAxes)
        return None
    top = float(s.gap_edges[-1] if gap_max is None else min(gap_max, s.gap_edges[-1]))
    ax.pcolormesh(s.rel_edges, s.gap_edges, s.classes, cmap=ListedColormap(CLASS_COLOURS),
                  norm=BoundaryNorm([-0.5, 0.5, 1.5, 2.5], 3), shading="flat")
    rel = np.linspace(s.rel_edges[0], s.rel_edges[-1], 241)
    gap = np.linspace(s.gap_edges[0], top, 321)
    R, G = np.meshgrid(rel, gap)
    V = table.interpolate(G, R, np.full_like(R, s.ego_centre))
    if np.nanmin(V) < 0.0 < np.nanmax(V):
        ax.contour(R, G, V, levels=[0.0], colors=["k"], linewidths=1.6)
    if data is not None:
        dg, dr, de = (np.asarray(x, float) for x in data)
        sel = np.abs(de - ego) <= DATA_BAND
        cls = cell_classes(cert, dg[sel], dr[sel], de[sel])
        for c, style in ((FS_ALLOWED, dict(s=4, c="tab:blue", marker="o")),
                         (FALLBACK_ONLY, dict(s=10, c="tab:purple", marker="^")),
                         (OUTSIDE, dict(s=8, c="tab:red", marker="x"))):
            on = cls == c
            ax.scatter(dr[sel][on], dg[sel][on], gid=f"data-class-{c}", **style)
    n = s.counts()
    share = n["hj_in_W"] / n["hj_cells"] if n["hj_cells"] else float("nan")
    ax.text(0.98, 0.97, f"W ∩ HJ / HJ {share:.1%}\nFS-allowed cells {n['fs_allowed']}\n"
            f"fallback-only cells {n['fallback_only']}", transform=ax.transAxes, ha="right", va="top",
            fontsize=6.5, bbox=dict(facecolor="white", alpha=0.8, edgecolor="none"))
    ax.set_xlim(s.rel_edges[0], s.rel_edges[-1])
    ax.set_ylim(s.gap_edges[0], top)
    ax.set_title(f"W, ego cells {s.ego_lo:g}-{s.ego_hi:g} m/s", fontsize=10)
    ax.set_xlabel("rel_speed (m/s)", fontsize=8)
    ax.set_ylabel("gap (m)", fontsize=8)
    ax.tick_params(labelsize=7)
    if legend:
        ax.legend(handles=_legend_handles(data is not None), loc="upper left", fontsize=6.5, framealpha=0.9)
    return s


def draw_w_row(fig: Any, table: SafetyTable, cert: Certificate, speeds: Sequence[float],
               data: tuple[np.ndarray, np.ndarray, np.ndarray] | None, gap_max: float | None,
               bottom: float, height: float) -> list[WSlice | None]:
    """One row of W slices across the figure's width, with a caption naming the assumptions."""
    m = cert.meta
    eb = m.get("error_bounds", {})
    units = (("gap", "m"), ("rel_speed", "m/s"), ("ego_speed", "m/s"))
    fig.text(0.5, bottom + height + 0.062,
             f"Certified invariant set W (fs-reach certify): command period {m.get('T', float('nan')):g} s, "
             f"input ages radar {m.get('latency_radar_s', float('nan')):g} s / ego "
             f"{m.get('latency_ego_s', float('nan')):g} s, errors "
             + ", ".join(f"{k} {eb[k]:g} {u}" for k, u in units if k in eb)
             + "; HJ boundary V = 0 in black",
             ha="center", va="bottom", fontsize=11)
    n = max(len(speeds), 1)
    left, right, gapw = 0.04, 0.98, 0.025
    width = (right - left - (n - 1) * gapw) / n
    out = []
    for i, ego in enumerate(speeds):
        ax = fig.add_axes((left + i * (width + gapw), bottom, width, height))
        out.append(draw_w_slice(ax, table, cert, float(ego), data=data, gap_max=gap_max))
    # one legend for the row, under the caption: the panels are narrow and full of cells
    fig.legend(handles=_legend_handles(data is not None), loc="upper center", ncol=7, fontsize=8.5,
               bbox_to_anchor=(0.5, bottom + height + 0.06), frameon=False)
    return out
