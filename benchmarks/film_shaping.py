"""What shapes the film: `film-solidification` with and without surface tension and with other wetting.

    python benchmarks/film_shaping.py --runs RUNS [--dx 1e-3] [--only NAME ...]
        [--docs [--also RUNS2 ...] --conclusion FILE]

Runs the case (its own settings, at ``--dx`` if given) as these variants, each into RUNS/NAME:

* ``gamma-0``        surface_tension.coefficient = 0 (no surface tension at all)
* ``case``           the case as shipped: gamma = 0.028 N/m, wetting = "perfect" (the paper's)
* ``angle-60``       wetting = "contact-angle", contact_angle_deg = 60
* ``angle-90``       wetting = "contact-angle", contact_angle_deg = 90

A variant whose RUNS/NAME/summary.json says ``completed`` is not run again.  From each run's
diagnostics.csv it reads the front's position, its width across the slope (what lies within
5 mm of the front) and the number of separate streams there (analysis.film.film_monitor), and
writes RUNS/film_shaping.json (the series and each run's summary figures) and
RUNS/film_shaping.png (width and streams against time, one line per variant).  ``--docs``
writes docs/film-shaping.md from the JSON, with a section for RUNS and for each folder of
``--also`` (runs at other spacings, made by this script), and copies their pictures to
docs/images/film-shaping-<dx>mm.png; ``--conclusion FILE`` is the page's written conclusion.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CASE = "film-solidification"
VARIANTS = {
    "gamma-0": ["surface_tension.coefficient=0.0"],
    "case": [],
    "angle-60": ["surface_tension.wetting=contact-angle", "surface_tension.contact_angle_deg=60.0"],
    "angle-90": ["surface_tension.wetting=contact-angle", "surface_tension.contact_angle_deg=90.0"],
}
LABELS = {
    "gamma-0": "no surface tension",
    "case": "the case: γ = 0.028 N/m, perfect wetting",
    "angle-60": "γ = 0.028 N/m, contact angle 60°",
    "angle-90": "γ = 0.028 N/m, contact angle 90°",
}
SUMMARY_KEYS = ("front_position", "time_to_stop", "front_width", "front_width_max", "rivulet_count",
                "solid_fraction", "mass_change", "particles_removed", "steps")


def completed(out: Path) -> bool:
    p = out / "summary.json"
    return p.exists() and json.loads(p.read_text()).get("status") == "completed"


def run_variant(name: str, out: Path, dx: float | None) -> None:
    """shizuku run CASE --out OUT with the variant's settings (and dx)."""
    cmd = [sys.executable, "-m", "shizuku", "run", CASE, "--out", str(out)]
    sets = list(VARIANTS[name]) + ([f"numerics.dx={dx}"] if dx else [])
    for s in sets:
        cmd += ["--set", s]
    print(" ".join(cmd[1:]), flush=True)
    subprocess.run(cmd, check=True)


def series(out: Path) -> dict:
    """time, front_position, front_width, front_streams from the run's diagnostics.csv."""
    cols = {"time": [], "front_position": [], "front_width": [], "front_streams": []}
    with open(out / "diagnostics.csv", newline="") as f:
        for row in csv.DictReader(f):
            for k in cols:
                cols[k].append(float(row[k]))
    return cols


def resolved(out: Path) -> tuple[float, float]:
    """dx [m] and the inclined plane's length [m] from the run's resolved config.toml."""
    import tomllib

    cfg = tomllib.loads((out / "config.toml").read_text())
    return float(cfg["numerics"]["dx"]), max(float(w["length"]) for w in cfg["wall"] if w["shape"] == "plane")


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 3.8))
    for name, r in results["variants"].items():
        s = r["series"]
        ax[0].plot(s["time"], [1e3 * v for v in s["front_position"]], label=LABELS[name])
        ax[1].plot(s["time"], [1e3 * v for v in s["front_width"]])
        ax[2].step(s["time"], s["front_streams"], where="post")
    ax[0].set_ylabel("front position down the slope [mm]")
    ax[1].set_ylabel("front width across the slope [mm]")
    ax[2].set_ylabel("streams at the front")
    for a in ax:
        a.set_xlabel("time [s]")
        a.grid(alpha=0.3)
    ax[0].legend(fontsize=7)
    fig.suptitle(f"{CASE} at dx = {results['dx'] * 1e3:g} mm")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def width_at(series: dict, t: float) -> float:
    """The front's width [m] at the output row nearest to time t."""
    i = min(range(len(series["time"])), key=lambda k: abs(series["time"][k] - t))
    return series["front_width"][i]


def image_name(dx: float) -> str:
    return f"film-shaping-{dx * 1e3:g}mm.png"


def docs_table(results: dict) -> list[str]:
    rows = []
    for name, r in results["variants"].items():
        s = r["summary"]
        stop = s.get("time_to_stop")
        if max(r["series"]["front_position"]) >= r["slope_length"] - 5e-3:
            stop_text = "runs off the slope's end"
        else:
            stop_text = "does not stop" if stop is None else f"{stop:.2f}"
        rows.append(f"| {LABELS[name]} | {1e3 * s['front_position']:.1f} | {stop_text} | "
                    f"{1e3 * width_at(r['series'], 1.0):.0f} | {1e3 * s['front_width']:.1f} | {s['rivulet_count']} | "
                    f"{100 * s['solid_fraction']:.1f} | {s['particles_removed']} |")
    dx = results["dx"]
    return [
        f"## dx = {dx * 1e3:g} mm",
        "",
        "```",
        results["command"],
        "```",
        "",
        "| variant | front [mm] | stops at [s] | width at 1 s [mm] | width [mm] | streams | solid [%] | removed |",
        "|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        f"![front position, width and streams against time at dx = {dx * 1e3:g} mm](images/{image_name(dx)})",
        "",
    ]


def docs_page(all_results: list[dict], conclusion: str) -> str:
    lines = [
        "# What shapes the film",
        "",
        f"`{CASE}` run with and without surface tension and with contact-angle wetting, everything else",
        "as the case ships it except the spacing (the case's own is 0.5 mm). Each section is generated",
        "by its command from the result file it writes (`film_shaping.json`). Front: the furthest",
        "liquid or solid down the slope; width and streams: across the slope, within 5 mm of the front",
        "(gaps wider than 2 dx separate streams; `analysis/film.py`). Figures at the end time, 4 s,",
        "except the width at 1 s.",
        "",
    ]
    for results in all_results:
        lines += docs_table(results)
    lines += ["## What it shows", "", conclusion.strip(), ""]
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=Path, required=True)
    ap.add_argument("--dx", type=float, default=None, help="particle spacing [m] (default: the case's)")
    ap.add_argument("--only", nargs="*", default=None, choices=sorted(VARIANTS))
    ap.add_argument("--conclusion", type=Path, default=None,
                    help="a text file with the written conclusion to put under the table (--docs)")
    ap.add_argument("--docs", action="store_true")
    ap.add_argument("--also", type=Path, nargs="*", default=[],
                    help="further RUNS folders (at other spacings, with their film_shaping.json) for the page")
    args = ap.parse_args(argv)
    args.runs.mkdir(parents=True, exist_ok=True)
    names = args.only or list(VARIANTS)
    for name in names:
        out = args.runs / name
        if not completed(out):
            run_variant(name, out, args.dx)
    command = "python benchmarks/film_shaping.py --runs RUNS" + (f" --dx {args.dx:g}" if args.dx else "")
    results = {"case": CASE, "command": command, "variants": {}}
    for name in VARIANTS:
        out = args.runs / name
        if not completed(out):
            continue
        summary = json.loads((out / "summary.json").read_text())
        dx, slope = resolved(out)
        results["dx"] = dx
        results["variants"][name] = {"summary": {k: summary.get(k) for k in SUMMARY_KEYS}, "series": series(out),
                                     "slope_length": slope}
    if args.conclusion is not None:
        results["conclusion"] = args.conclusion.read_text()
    (args.runs / "film_shaping.json").write_text(json.dumps(results, indent=1))
    plot(results, args.runs / "film_shaping.png")
    for name, r in results["variants"].items():
        s = r["summary"]
        print(f"{name:9s} front {1e3 * s['front_position']:6.1f} mm  stop {s['time_to_stop']}  width "
              f"{1e3 * s['front_width']:5.1f} mm (max {1e3 * s['front_width_max']:5.1f})  streams {s['rivulet_count']}  "
              f"solid {100 * s['solid_fraction']:5.1f} %  removed {s['particles_removed']}")
    if args.docs:
        import shutil

        folders = [args.runs] + list(args.also)
        all_results = [results] + [json.loads((d / "film_shaping.json").read_text()) for d in args.also]
        for r, d in zip(all_results, folders):
            shutil.copy(d / "film_shaping.png", ROOT / "docs" / "images" / image_name(r["dx"]))
        all_results.sort(key=lambda r: -r["dx"])
        (ROOT / "docs" / "film-shaping.md").write_text(docs_page(all_results, results.get("conclusion", "")))
        print(f"wrote {ROOT / 'docs' / 'film-shaping.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
