"""``shizuku validate``: the validation table of SPEC §4, run and reported.

Every row of the table is listed in the report: measured against its reference where the
capability exists, marked *not implemented* (a failure) where it does not yet, never left out.
``--quick`` runs coarse, CI-sized versions; ``--full`` the publication ones.
"""

from __future__ import annotations

import html
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np

from . import analysis
from .analysis.rows import Check
from .config import config_from_tree
from .io.atomic import write_text
from .io.provenance import metadata_line, provenance
from .run import strict_json


def prepared_surface(body: dict, dx: float, keep=None, move=None, fit_radius: float | None = None):
    """A Simulation of one body with surface particles, normals and curvatures computed (no step
    taken).  ``keep``/``move`` cut the body's particles and move them (e.g. an ellipsoid)."""
    from .physics import surface
    from .records import fields, pairs
    from .physics.density import summation_density
    from .run import Simulation

    st = {"coefficient": 0.07}
    if fit_radius is not None:
        st["fit_radius"] = fit_radius
    cfg = config_from_tree({"case": {"name": "surface", "end_time": 0.01, "output_interval": 0.01},
                            "physics": {"gravity": [0, 0, 0]}, "numerics": {"dx": dx},
                            "surface_tension": st, "body": [body]}, "validation")
    sim = Simulation(cfg, None)
    sim.initialise()
    s = sim.state
    if keep is not None:
        s.keep(keep(s.x))
        s.x[:] = move(s.x)
        sim.rebuild()
        s = sim.state
        summation_density(fields(s), pairs(sim.nl), sim.par.kernel)
    ws = sim.ws
    surface.detect(fields(s), pairs(sim.nl), None, sim.par.kernel, sim.par.rho0, ws.surface_fields())
    sim.tension.curvatures(s, ws, sim.par)
    return sim


def conformed_ellipsoid(axes, dx: float):
    """(keep, move, inner axes): lattice points inside the ellipsoid, the outermost shell moved onto
    the ellipsoid half a spacing inside (as spheres are conformed)."""
    A = np.asarray(axes, float)
    Ai = A - 0.5 * dx

    def keep(x):
        return ((x / A) ** 2).sum(axis=1) <= 1.0

    def move(x):
        f = np.sqrt(((x / Ai) ** 2).sum(axis=1))
        shell = np.sqrt(((x / A) ** 2).sum(axis=1)) > 1 - 1.5 * dx / A.min()
        out = x.copy()
        out[shell] /= f[shell, None]
        return out

    return keep, move, Ai


def ellipsoid_tip_errors(axes, dx: float) -> list[tuple[str, float, float, float, float]]:
    """(tip, kappa1, exact1, kappa2, exact2) at the six axis tips of a conformed ellipsoid."""
    keep, move, Ai = conformed_ellipsoid(axes, dx)
    A = np.asarray(axes, float)
    sim = prepared_surface({"shape": "box", "lo": list(-A - dx), "hi": list(A + dx)}, dx, keep, move)
    s, st, surf = sim.state, sim.tension, sim.ws.surface == 1
    rows = []
    for ax in range(3):
        o = [i for i in range(3) if i != ax]
        kin = np.array(sorted([Ai[ax] / Ai[o[0]] ** 2, Ai[ax] / Ai[o[1]] ** 2], reverse=True))
        exact = kin / (1 + kin * 0.5 * dx)          # the parallel surface half a spacing further out
        for sign in (1, -1):
            tip = np.zeros(3)
            tip[ax] = sign * Ai[ax]
            near = surf & (np.linalg.norm(s.x - tip, axis=1) < 1.5 * dx)
            rows.append((f"{'+-'[sign < 0]}{'xyz'[ax]}", float(st.kappa1[near].mean()), float(exact[0]),
                         float(st.kappa2[near].mean()), float(exact[1])))
    return rows


def check_kernel(quick, out):
    from .kernels import dw_over_r, lattice_moments, sigma3d, w

    c = Check("kernel", "sum m W / rho0 = 1 and sum grad W = 0 on a full lattice", "1e-3")
    hf = 1.2
    S = lattice_moments(hf)[0]
    n = 4
    g = np.arange(-n, n + 1, dtype=float)
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    pts = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])   # neighbours of a lattice particle, dx = 1
    r = np.linalg.norm(pts, axis=1)
    wsum = sum(w(float(ri), hf, sigma3d(hf) / S) for ri in r)
    gsum = np.abs(sum(dw_over_r(float(ri), hf, sigma3d(hf)) * p for ri, p in zip(r, pts)))
    err = max(abs(wsum - 1.0), float(np.max(gsum)) * hf)
    c.measured = f"largest of abs(sum W dx^3 - 1) and h abs(sum grad W) dx^3: {err:.2e}"
    c.error = err
    c.passed = err < 1e-3
    return c


def check_neighbours(quick, out):
    from .neighbors import brute_force, build_lists, sort_order

    c = Check("neighbour search", "brute force, periodic images included", "exact")
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 1, (600, 3))
    box = np.array([1.0, 1.0, 0.0])
    order, grid, cs = sort_order(x, 0.2, np.zeros(3), np.ones(3), (True, True, False))
    xs = x[order]
    nl = build_lists(xs, np.ones(len(xs), np.bool_), grid, cs, 0.2, (True, True, False), box)
    ref = brute_force(xs, 0.2, box)
    bad = sum(set(nl.nbr[nl.start[i]:nl.start[i + 1]].tolist()) != ref[i] for i in range(len(xs)))
    c.measured = f"{bad} of {len(xs)} particles with a different neighbour set"
    c.error = float(bad)
    c.passed = bad == 0
    return c


def check_curvature(quick, out):
    c = Check("curvature of a sphere and an ellipsoid", "kappa = 2/R; both principal curvatures of an ellipsoid",
              "mean within 5 %, principal within 10 %")
    dx = 1e-4
    sim = prepared_surface({"shape": "sphere", "center": [0, 0, 0], "radius": 1e-3}, dx)
    surf = sim.ws.surface == 1
    kR = sim.tension.kappa[surf] * 1e-3
    rows = ellipsoid_tip_errors([1.5e-3, 1.25e-3, 1.1e-3], dx)
    worst = max(max(abs(k1 / e1 - 1), abs(k2 / e2 - 1)) for _, k1, e1, k2, e2 in rows)
    sphere_err = abs(kR.mean() / 2 - 1)
    c.measured = (f"sphere R = 10 dx: mean kappa R = {kR.mean():.4f} (std {kR.std():.3f}); ellipsoid tips: "
                  f"worst principal-curvature error {100 * worst:.1f} %")
    c.error = max(sphere_err, worst)
    c.passed = sphere_err < 0.05 and worst < 0.10
    c.details = {"ellipsoid_tips": rows}
    return c


# the rows: the operators' own checks, then those of every case analysis (analysis.ANALYSES)
CHECKS = [check_kernel, check_neighbours, check_curvature] + [
    check for case in analysis.ANALYSES.values() for check in case.checks]


def check_key(fn) -> str:
    """The short name that selects a row (``validate --only``): its function's name less ``check_``."""
    return fn.__name__.removeprefix("check_")


def select_checks(only=None) -> list:
    """The rows of :data:`CHECKS` named in ``only`` (their :func:`check_key`), in the table's
    order; all of them when ``only`` is empty.  An unknown name is a CaseError (a bad option)
    that lists the names."""
    from .errors import CaseError

    if not only:
        return list(CHECKS)
    keys = [check_key(fn) for fn in CHECKS]
    unknown = [k for k in only if k not in keys]
    if unknown:
        raise CaseError(f"validate --only: no check named {', '.join(map(repr, unknown))}; "
                        f"the checks are {', '.join(keys)}")
    return [fn for fn in CHECKS if check_key(fn) in only]


def run_check(fn, quick: bool, out: Path) -> Check:
    """One row: run it, time it and set its status (pass or fail where it is measured)."""
    t0 = time.perf_counter()
    c = fn(quick, out)
    c.seconds = time.perf_counter() - t0
    if c.status not in ("not implemented", "not run"):
        c.status = "pass" if c.passed else "fail"
    return c


def validate(out: Path, quick: bool = True, log=print, only=None) -> list[Check]:
    """Run the rows (all, or those named in ``only``) into ``out`` and write the report there."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    results = []
    for fn in select_checks(only):
        c = run_check(fn, quick, out)
        log(f"{c.status:>16}  {c.name}: {c.measured}")
        results.append(c)
    write_report(out, results, quick)
    return results


def write_report(out: Path, results: list[Check], quick: bool) -> None:
    mode = "--quick" if quick else "--full"
    n_pass = sum(c.status == "pass" for c in results)
    meta = provenance()
    total = sum(c.seconds for c in results)
    head = (f"# shizuku validation report ({mode})\n\n{n_pass} of {len(results)} checks pass (SPEC §4).\n\n"
            f"{metadata_line(meta)} Generated by `shizuku validate {mode} --out DIR` in {total / 60:.1f} min.\n\n")
    rows = ["| check | reference | target | measured | status |", "|---|---|---|---|---|"]
    for c in results:
        rows.append(f"| {c.name} | {c.reference} | {c.target} | {c.measured} | **{c.status}** |")
    imgs = "".join(f"\n![{c.name}]({Path(c.plot).name})\n" for c in results if c.plot)
    write_text(out / "report.md", head + "\n".join(rows) + "\n" + imgs)
    body = "".join(
        f"<tr><td>{html.escape(c.name)}</td><td>{html.escape(c.reference)}</td><td>{html.escape(c.target)}</td>"
        f"<td>{html.escape(c.measured)}</td><td class='{c.status.replace(' ', '-')}'>{c.status}</td></tr>"
        for c in results)
    pics = "".join(f"<figure><img src='{Path(c.plot).name}' width='480'><figcaption>{html.escape(c.name)}"
                   f"</figcaption></figure>" for c in results if c.plot)
    page = (f"<!doctype html><meta charset='utf-8'><title>shizuku validation</title><style>"
            f"body{{font-family:sans-serif}} td,th{{border:1px solid #ccc;padding:4px}} table{{border-collapse:collapse}}"
            f".pass{{color:green}} .fail,.not-implemented,.not-run{{color:#b00}}</style>"
            f"<h1>shizuku validation report ({mode})</h1><p>{n_pass} of {len(results)} checks pass (SPEC §4).</p>"
            f"<table><tr><th>check</th><th>reference</th><th>target</th><th>measured</th><th>status</th></tr>{body}"
            f"</table>{pics}")
    write_text(out / "report.html", page)
    write_text(out / "report.json", strict_json([asdict(c) for c in results]))
