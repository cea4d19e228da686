"""Where and when a result was made: machine, commit and date, for the metadata line of a
generated page (the validation report, docs/performance.md)."""

from __future__ import annotations

import os
import platform
import subprocess
from datetime import date
from pathlib import Path


def machine() -> str:
    """CPU model, core count, OS and Python version."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, Python {platform.python_version()}"


def commit(where: Path | None = None) -> str:
    """The short hash of the checkout holding this package ('+' where its tracked files differ
    from it), or 'unknown' outside a git checkout."""
    where = Path(__file__).resolve().parent if where is None else where
    try:
        run = lambda *a: subprocess.run(["git", *a], cwd=where, capture_output=True, text=True,  # noqa: E731
                                        check=True).stdout.strip()
        return run("rev-parse", "--short", "HEAD") + ("+" if run("status", "--porcelain", "--untracked-files=no")
                                                      else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def provenance() -> dict:
    """{"machine", "commit", "date"} of a result made now."""
    return {"machine": machine(), "commit": commit(), "date": date.today().isoformat()}


def metadata_line(meta: dict) -> str:
    return (f"*Machine: {meta.get('machine', 'unknown')}; commit {meta.get('commit', 'unknown')}; "
            f"{meta.get('date', 'undated')}.*")
