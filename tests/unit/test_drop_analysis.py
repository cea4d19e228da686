"""Drop oscillation metrics against synthetic signals with known period and damping."""

import math

import numpy as np

from shizuku.analysis import damping_time, oscillation_period


def test_period_and_damping_of_a_damped_cosine():
    t = np.linspace(0.0, 6.0, 601)
    y = 1e-4 * np.exp(-t / 2.5) * np.cos(2 * math.pi * t / 0.37) + 3e-5
    period, n = oscillation_period(t, y)
    assert abs(period / 0.37 - 1) < 0.01 and n > 10
    tau, halves = damping_time(t, y)
    assert abs(tau / 2.5 - 1) < 0.03 and halves > 20


def test_undamped_and_too_short_signals():
    t = np.linspace(0.0, 3.0, 301)
    tau, _ = damping_time(t, np.cos(2 * math.pi * t / 0.4))
    assert tau > 100.0
    tau, n = damping_time(t[:4], np.cos(t[:4]))
    assert math.isnan(tau) and n == 0


def test_colour_volume_of_a_lattice_block():
    """The colour-function volume: the block's cells (20^3), insensitive to disorder, sensitive to
    compression."""
    from shizuku.analysis import colour_volume
    n = 20
    g = np.arange(n) + 0.5
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    x = np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
    v = colour_volume(x, 1.0, 1.2)
    assert abs(v / n ** 3 - 1) < 0.02          # edges and corners are rounded off
    rng = np.random.default_rng(0)
    assert abs(colour_volume(x + rng.normal(0.0, 0.1, x.shape), 1.0, 1.2) / v - 1) < 0.005
    c = x.mean(axis=0)
    assert colour_volume(c + 0.98 * (x - c), 1.0, 1.2) / v - 1 < -0.03
