import numpy as np
import pytest

from shizuku.config import config_from_tree


@pytest.fixture
def periodic_cube():
    """A fully periodic 12^3 lattice of water, no gravity, no walls."""
    L = 0.012
    return config_from_tree({
        "case": {"name": "cube", "end_time": 0.01, "output_interval": 0.01},
        "numerics": {"dx": 1e-3}, "physics": {"gravity": [0, 0, 0]},
        "body": [{"shape": "box", "lo": [0, 0, 0], "hi": [L, L, L]}],
        "domain": {"lo": [0, 0, 0], "hi": [L, L, L], "periodic": [True, True, True]},
    }, "test")


def lattice(n, dx=1.0):
    g = (np.arange(n) + 0.5) * dx
    X, Y, Z = np.meshgrid(g, g, g, indexing="ij")
    return np.column_stack([X.ravel(), Y.ravel(), Z.ravel()])
