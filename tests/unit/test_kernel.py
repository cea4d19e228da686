"""Kernel normalisation and gradients on a full lattice (SPEC §4: 1e-3)."""

import math

import numpy as np
import pytest

from shizuku.kernels import dw_over_r, lattice_moments, lattice_sum, sigma3d, w


def _grad_factors(r, h, sig):
    """(dW/dr)/r at each distance r."""
    return np.array([dw_over_r(ri, h, sig) for ri in r])


def _lattice_offsets(hf):
    n = int(math.ceil(2 * hf)) + 1
    g = np.arange(-n, n + 1, dtype=float)
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])


def _normalised_lattice(hf):
    """(offsets d, distances r, S, K) of a full lattice around a particle (dx = 1)."""
    S, K, _ = lattice_moments(hf)
    d = _lattice_offsets(hf)
    return d, np.linalg.norm(d, axis=1), S, K


@pytest.mark.parametrize("hf", [1.2, 1.5, 2.0])
def test_raw_normalisation_and_zero_gradient_sum(hf):
    h = hf  # dx = 1
    d = _lattice_offsets(hf)
    r = np.linalg.norm(d, axis=1)
    ws = np.array([w(ri, h, sigma3d(h)) for ri in r])
    assert np.all(ws >= 0)
    assert abs(ws.sum() - 1.0) < 2e-3          # raw M4 quadrature on the lattice
    f = _grad_factors(r, h, sigma3d(h))
    grad_sum = (f[:, None] * (-d)).sum(axis=0)  # sum_b grad_a W_ab with x_a - x_b = -d
    assert np.all(np.abs(grad_sum) < 1e-12)


def test_default_h_within_spec_tolerance():
    assert abs(lattice_sum(1.2) - 1.0) < 1e-3   # SPEC §4 target 1e-3 at the default h = 1.2 dx


def test_normalised_density_is_exact_on_lattice():
    hf = 1.2
    d, r, S, K = _normalised_lattice(hf)
    sig = sigma3d(hf) / S
    assert abs(sum(w(ri, hf, sig) for ri in r) - 1.0) < 1e-12


def test_kernel_integrates_to_one_continuously():
    h = 1.0
    r = np.linspace(0, 2 * h, 20001)
    vals = np.array([w(ri, h, sigma3d(h)) for ri in r])
    integral = np.trapezoid(4 * np.pi * r ** 2 * vals, r)
    assert abs(integral - 1.0) < 1e-6


def test_gradient_matches_finite_difference():
    h, sig = 1.3, sigma3d(1.3)
    for r in [0.1, 0.7, 1.0, 1.5, 1.99]:
        fd = (w(r + 1e-6, h, sig) - w(r - 1e-6, h, sig)) / 2e-6
        assert abs(dw_over_r(r, h, sig) * r - fd) < 1e-6 * max(1, abs(fd))


def test_gradient_of_linear_field_on_lattice():
    """sum_b V_b (f_b - f_a) grad_a W_ab = grad f for f linear, with the K normalisation."""
    hf = 1.2
    d, r, S, K = _normalised_lattice(hf)
    sig_g = sigma3d(hf) / K
    c = np.array([0.3, -1.7, 2.5])
    f = _grad_factors(r, hf, sig_g)
    grad = ((d @ c)[:, None] * f[:, None] * (-d)).sum(axis=0)
    assert np.allclose(grad, c, rtol=1e-10, atol=1e-12)


def _piecewise(r, h, sig):
    """The M4 kernel and (dW/dr)/r written piece by piece, as in Monaghan & Lattanzio 1985."""
    q = r / h
    if q < 1.0:
        return sig * (1 - 1.5 * q * q + 0.75 * q ** 3), sig * (-3.0 + 2.25 * q) / h ** 2
    if q < 2.0:
        return sig * 0.25 * (2 - q) ** 3, -sig * 0.75 * (2 - q) ** 2 / (h * r)
    return 0.0, 0.0


def test_branch_free_forms_equal_the_pieces_and_vanish_beyond_the_support():
    """kernels.w and dw_over_r are evaluated without branches (the pair loops do not test the
    distance, relying on them being exactly 0 past 2h); they must equal the piecewise formulas,
    be finite at r = 0 and be exactly 0 at and beyond 2h."""
    h, sig = 1.2e-4, sigma3d(1.2e-4)
    r = np.concatenate([np.linspace(0.0, 2.6 * h, 2601), [h, 2 * h, 1e-20, 10 * h]])
    for ri in r:
        wp, gp = _piecewise(ri, h, sig)
        assert w(ri, h, sig) == pytest.approx(wp, rel=1e-12, abs=1e-12 * sig)
        assert dw_over_r(ri, h, sig) == pytest.approx(gp, rel=1e-12, abs=1e-12 * sig / h ** 2)
        if ri >= 2 * h:
            assert w(ri, h, sig) == 0.0 and dw_over_r(ri, h, sig) == 0.0
    assert math.isfinite(dw_over_r(0.0, h, sig)) and w(0.0, h, sig) == sig
