"""Shared fixtures and reference helpers for the momex_opt core tests.

Everything here is an *independent* reference: values typed from the paper, closed
forms written out by hand, or plain numpy/scipy linear algebra on matrices. Nothing
calls the code under test to produce an expected value.
"""

import math

import numpy as np
import pytest

import momex_opt as mx

#: Earth's gravitational parameter, m^3/s^2 (WGS-84), typed here rather than imported
#: from momex_opt.constants so that the reference mean motion is independent.
MU_WGS84 = 3.986004418e14


def mean_motion(radius, mu=MU_WGS84):
    """Circular-orbit mean motion n = sqrt(mu / r^3), rad/s (Kepler's third law)."""
    return math.sqrt(mu / radius**3)


def nondim(A, n):
    """Dimensionless form of a second-order state matrix ``[[0, I], [K, D]]``.

    With tau = n t and w = q' / n the state ``[q, w]`` evolves with
    ``[[0, I], [K / n^2, D / n]]``: a similarity transform of ``A / n``, so the
    eigenvalues are exactly s / n, but every block is O(1) instead of mixing 1 and n^2
    (n ~ 1e-3 rad/s in LEO), which keeps LAPACK's balancing and np.poly well scaled.
    """
    A = np.asarray(A, dtype=float)
    h = A.shape[0] // 2
    out = A / n
    out[:h, h:] *= n
    out[h:, :h] /= n
    return out


def eigs_nd(A, n):
    """Eigenvalues s / n of a state matrix, computed on the dimensionless form."""
    return np.linalg.eigvals(nondim(A, n))


def abscissa_nd(A, n):
    """Spectral abscissa max Re(s) / n, computed on the dimensionless form."""
    return float(eigs_nd(A, n).real.max())


@pytest.fixture
def leo():
    """Reference orbit of the paper's simulations, r = 6800 km (Sec. V)."""
    return mx.Orbit(radius=6800e3)


@pytest.fixture
def paper_pair(leo):
    """The two-craft formation of Eq. (45): m1 = 1000 kg, m2 = 100 kg, z = (10, -100) m,
    y = 10 m, on the 6800 km orbit (Sec. V)."""
    return mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], leo, y=10.0)


@pytest.fixture
def five_craft(leo):
    """The five-craft chain of Eq. (47): equal masses 1000 kg, z = 20, 10, 0, -10, -20 m."""
    return mx.chain_equilibrium_from_positions([1000.0] * 5, [20.0, 10.0, 0.0, -10.0, -20.0],
                                               leo, y=10.0)


@pytest.fixture
def three_equal(leo):
    """Three equal masses, equal spacing (the case of Eq. 35-37), 10 m gaps."""
    return mx.chain_equilibrium([500.0] * 3, [10.0, 10.0], leo)
