"""diagnostics.csv: one row per output interval, columns named in SPEC §3 first."""

from __future__ import annotations

import csv
import io
from pathlib import Path

from ..timestep import REPORTED
from .atomic import write_text

SPEC_COLUMNS = ["time", "dt", "iterations", "density_error_max", "kinetic_energy",
                "momentum_x", "momentum_y", "momentum_z", "n_liquid", "n_solid"]
EXTRA_COLUMNS = (["step", "iterations_mean", "iterations_max", "nonconverged_steps", "retries", "dt_limit"]
                 + [f"dt_{k}" for k in REPORTED] + ["velocity_max", "pressure_max", "mass", "n_wall", "wall_time"])


class Diagnostics:
    def __init__(self, path: Path, extra: list[str] | None = None):
        self.path = Path(path)
        self.columns = SPEC_COLUMNS + EXTRA_COLUMNS + list(extra or [])
        self.rows: list[dict] = []

    def add(self, row: dict) -> None:
        """Append a row; keys not yet known (case-specific columns) become new columns."""
        for k in row:
            if k not in self.columns:
                self.columns.append(k)
        self.rows.append(row)

    def write(self) -> int:
        """The whole table as the file (atomically); returns its size [bytes]."""
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=self.columns, extrasaction="ignore", lineterminator="\n")
        w.writeheader()
        for r in self.rows:
            w.writerow({k: (f"{v:.10g}" if isinstance(v, float) else v) for k, v in r.items()})
        return write_text(self.path, buf.getvalue())

    def load_until(self, time: float) -> None:
        """Resume: keep the rows written up to the checkpoint's time."""
        if not self.path.exists():
            return
        with open(self.path, newline="") as f:
            for r in csv.DictReader(f):
                row = {k: _num(v) for k, v in r.items()}
                if row["time"] <= time * (1 + 1e-12):
                    self.add(row)


def _num(v: str):
    try:
        return int(v)
    except ValueError:
        try:
            return float(v)
        except ValueError:
            return v


def read_csv(path: Path) -> dict[str, list]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return {k: [_num(r[k]) for r in rows] for k in (rows[0].keys() if rows else [])}
