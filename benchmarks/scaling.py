"""How the cost grows with the problem: throughput.py over particle counts, in one table.

    python benchmarks/scaling.py [--particles 10000 100000 1000000] [--cases dam-break hydrostatic]
                                 [--steps 10] [--json results/scaling.json] [--plot scaling.png] [--merge]
                                 [--set KEY=VALUE ...]

Each (case, N) is measured in its own process (``throughput.py``: the first steps of the case
from rest after two untimed ones, so its peak memory is its own) and printed as one row:
liquid and wall particles, correction sweeps per step, particle-steps/s, particle-sweeps/s, wall
seconds per simulated second, peak resident memory per particle (walls counted) and, for the
tank, the rms pressure error against rho g (H - z).  A cost
linear in N keeps particle-steps/s flat down a case's rows; sweeps per step growing with N is
the pressure solve's share of the growth (the hydrostatic problem: these first steps are a
column at rest).  ``--json`` keeps the rows (at ``benchmarks/results/scaling.json`` they
also refresh docs/performance.md, benchmarks/report.py), ``--plot`` draws particle-steps/s and
sweeps per step against N, ``--merge`` measures some rows again into an existing file.  With the
position correction the first steps are a low estimate for the tank, whose sweeps a step rise
after them (docs/method.md, known limitations, gives the 10k tank past its first steps).  Nothing here is a test; timings vary by ~10 % run to run on a shared 2-core machine.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

from shizuku.io.provenance import provenance

HERE = Path(__file__).resolve().parent
RESULT = HERE / "results" / "scaling.json"


def measure(case: str, n: int, steps: int, overrides: list[str]) -> dict:
    sets = [a for o in overrides for a in ("--set", o)]
    out = subprocess.run([sys.executable, str(HERE / "throughput.py"), "--case", case, "--particles", str(n),
                          "--steps", str(steps), *sets], capture_output=True, text=True)
    if out.returncode != 0:
        return {"case": case, "overrides": list(overrides), "requested": n,
                "error": (out.stderr.strip().splitlines() or ["?"])[-1]}
    row = json.loads(out.stdout)
    row["requested"] = n
    return row


def label(r: dict) -> str:
    """The row's case and the overrides it ran with (one line of the plot's legend)."""
    return " ".join([r["case"], *r.get("overrides", [])])


def solver(r: dict) -> str:
    """The row's pressure solve: the scheme, and the projection's preconditioner."""
    scheme = r.get("scheme", "position-correction")
    return f"{scheme}, {r['preconditioner']}" if r.get("preconditioner") else scheme


def rms_error(r: dict) -> str:
    """The row's rms pressure error against rho g (H - z) in % of rho g H (the tank), or '-'."""
    e = r.get("case_figures", {}).get("pressure_rms_error")
    return "-" if e is None else f"{100 * e:.2g} %"


def warm_cache(cases: list[str], overrides: list[str]) -> None:
    """One small untimed run of each case first, so that numba's cache holds every kernel and no
    measured process compiles (a compile would count in the first row's peak memory)."""
    sets = [a for o in overrides for a in ("--set", o)]
    for case in cases:
        subprocess.run([sys.executable, str(HERE / "throughput.py"), "--case", case, "--particles", "2000",
                        "--steps", "1", *sets], capture_output=True, text=True)


def table(rows: list[dict]) -> str:
    head = (f"{'case':12s} {'liquid':>9s} {'walls':>9s} {'sweeps/step':>11s} {'p-steps/s':>10s} "
            f"{'p-sweeps/s':>11s} {'wall s/sim s':>12s} {'B/particle':>10s} {'rms P err':>9s}")
    lines = [head, "-" * len(head)]
    for r in rows:
        if "error" in r:
            lines.append(f"{r['case']:12s} {r['requested']:>9d}  failed: {r['error']}")
            continue
        lines.append(f"{r['case']:12s} {r['particles']:>9d} {r['wall_particles']:>9d} {r['iterations_mean']:>11.1f} "
                     f"{r['particle_steps_per_s']:>10.3g} {r['particle_sweeps_per_s']:>11.3g} "
                     f"{r['wall_seconds_per_simulated_second']:>12.4g} {r['peak_rss_bytes_per_particle']:>10.0f} "
                     f"{rms_error(r):>9s}")
    return "\n".join(lines)


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(9, 3.5))
    for case in dict.fromkeys(label(r) for r in rows):
        ok = [r for r in rows if label(r) == case and "error" not in r]
        n = [r["particles"] for r in ok]
        a1.loglog(n, [r["particle_steps_per_s"] for r in ok], "o-", label=case)
        a2.semilogx(n, [r["iterations_mean"] for r in ok], "o-", label=case)
    a1.set_xlabel("liquid particles")
    a1.set_ylabel("particle-steps / s")
    a2.set_xlabel("liquid particles")
    a2.set_ylabel("sweeps (CG iterations) / step")
    a1.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--particles", type=int, nargs="+", default=[10_000, 100_000, 1_000_000])
    ap.add_argument("--cases", nargs="+", default=["dam-break", "hydrostatic"])
    ap.add_argument("--steps", type=int, default=10, help="timed steps per row")
    ap.add_argument("--json", type=Path, default=None, help="write the rows here")
    ap.add_argument("--plot", type=Path, default=None, help="draw them here (PNG)")
    ap.add_argument("--merge", action="store_true",
                    help="keep the rows of the --json file that this run does not measure (same case and "
                         "requested N replaced), so that one row can be measured again")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE",
                    help="override a case key in every row of this run (throughput.py --set; repeatable)")
    args = ap.parse_args()
    warm_cache(args.cases, args.overrides)
    rows = []
    for case in args.cases:
        for n in args.particles:
            rows.append(measure(case, n, args.steps, args.overrides))
            print(table(rows[-1:]).splitlines()[-1], flush=True)
    if args.merge and args.json and args.json.is_file():
        old = json.loads(args.json.read_text())
        if old.get("steps") != args.steps:
            raise SystemExit(f"scaling.py --merge: {args.json} holds rows of {old.get('steps')} timed steps, "
                             f"this run {args.steps}")
        new = {(label(r), r["requested"]): r for r in rows}
        kept = [r for r in old["rows"] if (label(r), r["requested"]) not in new]
        order = {c: i for i, c in enumerate(dict.fromkeys([label(r) for r in old["rows"] + rows]))}
        rows = sorted(kept + rows, key=lambda r: (order[label(r)], r["requested"]))
    print()
    print(table(rows))
    if args.json:
        args.json.write_text(json.dumps({**provenance(), "steps": args.steps, "rows": rows}, indent=2) + "\n")
    if args.plot:
        plot(rows, args.plot)
    if args.json and args.json.resolve() == RESULT.resolve():
        import report

        print(report.write())


def page_table(summary: dict) -> str:
    """The rows of a result file as the performance page's Markdown table (report.py)."""
    lines = [f"The first {summary['steps']} timed steps of each case from rest (after two untimed ones), "
             "each row in its own process; peak memory is the process's resident peak (interpreter "
             "and compiled kernels included) over all particles, walls counted; the rms pressure error "
             "is the tank's, against rho g (H - z), in % of rho g H after those steps.  Sweeps per step are "
             "the position correction's Jacobi sweeps, or with the pressure scheme `projection` the "
             "conjugate-gradient iterations of its Poisson solve.  A row that ran with an override was "
             "measured by the same command with `--merge --set KEY=VALUE`: the multigrid rows with "
             "`--set solver.projection_preconditioner=amg`.",
             "",
             "| case | pressure solve | liquid | walls | sweeps/step | particle-steps/s | particle-sweeps/s "
             "| wall s / simulated s | peak memory [MB] | bytes/particle | rms pressure error |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in summary["rows"]:
        if "error" in r:
            lines.append(f"| {r['case']} | | {r['requested']} | failed: {r['error']} | | | | | | | |")
            continue
        lines.append(f"| {r['case']} | {solver(r)} | {r['particles']:,} "
                     f"| {r['wall_particles']:,} | {r['iterations_mean']:.1f} "
                     f"| {r['particle_steps_per_s']:.3g} | {r['particle_sweeps_per_s']:.3g} "
                     f"| {r['wall_seconds_per_simulated_second']:.4g} | {r['peak_rss_mb']:.0f} "
                     f"| {r['peak_rss_bytes_per_particle']:.0f} | {rms_error(r)} |")
    lines += ["", "![particle-steps/s and sweeps per step against N](images/scaling.png)"]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
