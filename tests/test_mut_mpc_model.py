"""The MPC's prediction model (mutation survivors of issue 13, momex_opt.mpc.model).

References: the zero-order hold by the block exponential (Van Loan, scipy.linalg.expm)
of the SI model of momex_opt.linear, the scales of the module docstring computed here
(l, l n, l n^2, F = m_max n^2 l), and the documented index sets.
"""

import numpy as np
import pytest
import scipy.linalg

import momex_opt as mx
from momex_opt.mpc import build_model, state_vector

ORBIT = mx.Orbit(radius=6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
FIVE = mx.chain_equilibrium([1000.0] * 5, [10.0] * 4, ORBIT, y=10.0)


def _zoh(A, B, dt):
    nx, nu = B.shape
    M = np.zeros((nx + nu, nx + nu))
    M[:nx, :nx], M[:nx, nx:] = A, B
    E = scipy.linalg.expm(M * dt)
    return E[:nx, :nx], E[:nx, nx:]


@pytest.mark.parametrize("eq", [PAIR, FIVE], ids=["pair", "five"])
@pytest.mark.parametrize("alpha_control", [False, True])
def test_scaled_model_is_the_zoh_of_the_hill_model(eq, alpha_control):
    N, L, dt = eq.nsats, eq.nlinks, 45.0
    Ai, Bi = mx.inplane_matrices(eq)
    Ao, Bo = mx.outofplane_matrices(eq)
    Bo = Bo[:, N:] if alpha_control else Bo[:, :N]
    A = scipy.linalg.block_diag(Ai, Ao)
    B = scipy.linalg.block_diag(Bi, Bo)
    Ad, Bd = _zoh(A, B, dt)
    ell, n = eq.length_scale, eq.n
    Sx = np.r_[np.full(2 * N, ell), np.full(2 * N, ell * n), np.full(N, ell),
               np.full(N, ell * n)]
    Su = np.r_[np.full(2 * N, ell * n**2),
               np.full(L, eq.masses.max() * n**2 * ell) if alpha_control
               else np.full(N, ell * n**2)]
    m = build_model(eq, dt, alpha_control=alpha_control)
    np.testing.assert_allclose(m.Sx, Sx, rtol=1e-14)
    np.testing.assert_allclose(m.Su, Su, rtol=1e-14)
    np.testing.assert_allclose(m.A * m.Sx[:, None] / m.Sx[None, :], Ad, rtol=1e-9,
                               atol=1e-12 * np.abs(Ad).max())
    np.testing.assert_allclose(m.B * m.Sx[:, None] / m.Su[None, :], Bd, rtol=1e-9,
                               atol=1e-12 * np.abs(Bd).max())
    assert (m.nstates, m.ninputs) == (6 * N, 2 * N + (L if alpha_control else N))
    assert m.dt == dt and type(m.dt) is float
    assert (m.nsats, m.nlinks, m.alpha_control) == (N, L, alpha_control)
    np.testing.assert_array_equal(m.thrust_inputs, np.arange(2 * N if alpha_control else 3 * N))
    pos = np.r_[np.arange(2 * N), 4 * N + np.arange(N)]
    np.testing.assert_array_equal(m.position_states, pos)
    np.testing.assert_array_equal(m.thrust_position_states(),
                                  np.arange(2 * N) if alpha_control else pos)


def test_state_vector_order_and_history():
    rng = np.random.default_rng(5)
    hill = rng.normal(size=(4, 2, 6))
    hill[..., :3] += PAIR.positions
    X = state_vector(PAIR, hill)
    assert X.shape == (4, 12)
    d = hill[..., :3] - PAIR.positions
    for k in range(4):
        want = [d[k, 0, 0], d[k, 0, 1], d[k, 1, 0], d[k, 1, 1],
                hill[k, 0, 3], hill[k, 0, 4], hill[k, 1, 3], hill[k, 1, 4],
                d[k, 0, 2], d[k, 1, 2], hill[k, 0, 5], hill[k, 1, 5]]
        np.testing.assert_allclose(X[k], want, rtol=0, atol=1e-14)
        np.testing.assert_array_equal(state_vector(PAIR, hill[k]), X[k])
    assert state_vector(PAIR, hill[0].tolist()).dtype == float
