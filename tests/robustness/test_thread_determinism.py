"""Runs are deterministic whatever the thread count: every parallel loop writes only its
own particle and sums its neighbours in list order, so 1 and 2 threads give the same bits.

Both compared runs must execute the same machine code: numba optimises a kernel it compiles in
the running process differently from the same kernel loaded from its cache (numba issue #10617),
which with fastmath changes the last bits.  A first run fills the cache, so that the two
compared runs both load it whatever ran before them."""

import os
import subprocess
import sys

import numpy as np

from shizuku.io import checkpoint


def _run(out, threads):
    env = dict(os.environ, NUMBA_NUM_THREADS=str(threads))
    subprocess.run([sys.executable, "-m", "shizuku", "run", "static-droplet", "--out", str(out), "--quiet",
                    "--set", "case.end_time=0.01", "--set", "case.output_interval=0.005",
                    "--set", "numerics.dx=2e-4"], check=True, env=env)
    s, meta = checkpoint.read(out / "checkpoint.h5")
    o = np.argsort(s.id)
    return s.x[o], s.v[o], s.p[o]


def test_one_and_two_threads_give_identical_results(tmp_path):
    _run(tmp_path / "warm-up", 1)      # compiles and caches every kernel of the case (see above)
    a = _run(tmp_path / "t1", 1)
    b = _run(tmp_path / "t2", 2)
    for u, w in zip(a, b):
        assert np.array_equal(u, w)
