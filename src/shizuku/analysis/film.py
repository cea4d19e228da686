"""The solidifying film on a slope (the paper's Fig. 2): its front, width and streams, the solid
fraction and when it stops."""

from __future__ import annotations

import math

import numpy as np

from ..state import SOLID, WALL, ParticleState


def _slope(cfg):
    """(origin, downhill unit vector) of the case's first inclined-plane wall, or of its first
    mesh wall: the file's +x axis, rotated as the case rotates the mesh, from its ``translate``
    (a slope modelled along +x from its top edge at the file's origin)."""
    for w in cfg.wall:
        if w.shape == "plane":
            a = math.radians(w.angle_deg)
            return np.asarray(w.origin, float), np.array([math.cos(a), 0.0, -math.sin(a)])
        if w.shape == "mesh":
            from ..mesh import rotation

            return np.asarray(w.translate, float), rotation(w.rotate_deg) @ np.array([1.0, 0.0, 0.0])
    raise ValueError("the film analysis needs a [[wall]] with shape = 'plane' or 'mesh'")


def _clusters_1d(y: np.ndarray, gap: float, min_count: int) -> int:
    """Number of groups of sorted values separated by more than ``gap`` with >= min_count members."""
    if y.size == 0:
        return 0
    y = np.sort(y)
    cuts = np.flatnonzero(np.diff(y) > gap)
    sizes = np.diff(np.concatenate([[0], cuts + 1, [y.size]]))
    return int(np.sum(sizes >= min_count))


def film_monitor(cfg, s: ParticleState) -> dict:
    """Front of the liquid-and-solid film on the slope: position along the slope from its top edge
    (the most downhill particle in a 2 dx cell holding at least 2 particles, so a lone splashed
    particle does not count; resolution about dx), width across the slope of what lies within 5 mm of the front, and
    the number of separate streams (gaps > 2 dx across y) in that band."""
    dx = cfg.numerics.dx
    origin, down = _slope(cfg)
    mat = s.phase != WALL
    x = s.x[mat]
    along = (x - origin) @ down
    key = np.floor(x / (2 * dx)).astype(np.int64)
    _, inv, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    dense = counts[inv.ravel()] >= 2
    if not dense.any():
        return {"front_position": 0.0, "front_width": 0.0, "front_streams": 0}
    front = float(along[dense].max())
    band = dense & (along > front - 5.0e-3)
    y = x[band, 1]
    return {"front_position": front, "front_width": float(y.max() - y.min() + dx),
            "front_streams": _clusters_1d(y, 2 * dx, 3)}


def film(cfg, s: ParticleState, t: float, diag: dict | None = None, initial: dict | None = None) -> dict:
    """Paper Fig. 2 metrics: front position and width, solid fraction, time to stop, rivulets."""
    m = film_monitor(cfg, s)
    n_mat = int((s.phase != WALL).sum())
    out = {"front_position": m["front_position"], "front_width": m["front_width"], "rivulet_count": m["front_streams"],
           "solid_fraction": float((s.phase == SOLID).sum() / n_mat) if n_mat else 0.0}
    if diag and diag.get("time"):
        tt = np.asarray(diag["time"], float)
        fp = np.asarray(diag["front_position"], float)
        # stopped: from the first row after which the front never again advances by more than dx
        moving = np.flatnonzero(fp[-1] - fp > cfg.numerics.dx)
        i_stop = int(moving[-1]) + 1 if moving.size else 0
        out["stopped"] = bool(i_stop < len(tt) - 1)
        out["time_to_stop"] = float(tt[i_stop]) if out["stopped"] else math.nan
        w = np.asarray(diag["front_width"], float)
        out["front_width_max"] = float(np.nanmax(w))
        out["front_width_min_after_max"] = float(np.nanmin(w[int(np.nanargmax(w)):]))
    return out
