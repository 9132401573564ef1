"""One along-track law: the linear model, the simulator's PD controller and the
certificate's gain matrix apply the same feedback (issue 7 item 2).

The reference is written out here by hand from the variant after Eq. (28): with the
relative law satellite i of chain c thrusts along-track with
``u_y,i = -kp_i (dy_i - ybar_c) - kd_i (dy'_i - ybar'_c)``,
``ybar_c = sum_{j in c} m_j dy_j / sum_{j in c} m_j``; with the absolute law
``u_y,i = -kp_i dy_i - kd_i dy'_i``; radially always ``u_x,i = -kp_i dx_i - kd_i dx'_i``.
"""

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.certify.certificate import pd_gain_matrix
from momex_opt.linear import along_track_projector
from momex_opt.exceptions import InputError
from momex_opt.sim import PDController, SimContext

RNG = np.random.default_rng(20261216)


def random_formation(rng):
    """Two to four chains of 1-4 satellites with random masses and spacings."""
    orbit = mx.Orbit(radius=rng.uniform(6.7e6, 4.3e7))
    parts = []
    for k in range(int(rng.integers(2, 5))):
        size = int(rng.integers(1, 5))
        masses = rng.uniform(10.0, 2000.0, size=size)
        if size == 1:
            parts.append(mx.chain_equilibrium(masses, [], orbit, y=30.0 * k))
        else:
            parts.append(mx.chain_equilibrium(masses, rng.uniform(5.0, 80.0, size=size - 1),
                                              orbit, y=30.0 * k))
    return mx.combine_equilibria(parts)


def hand_law(eq, kp, kd, along_track, hill):
    """Thrust (N, 3) of the PD law written out satellite by satellite (module docstring)."""
    dq = hill[:, :3] - eq.positions
    v = hill[:, 3:]
    u = np.zeros((eq.nsats, 3))
    for c in eq.chains():
        m = eq.masses[c]
        ybar = m @ dq[c, 1] / m.sum()
        vbar = m @ v[c, 1] / m.sum()
        for i in c:
            ey, ev = (dq[i, 1] - ybar, v[i, 1] - vbar) if along_track == "relative" else \
                (dq[i, 1], v[i, 1])
            u[i, 0] = -kp[i] * dq[i, 0] - kd[i] * v[i, 0]
            u[i, 1] = -kp[i] * ey - kd[i] * ev
    return u


def inplane_state(eq, hill):
    """The in-plane state of momex_opt.linear, (4N,): positions then rates, x/y per satellite."""
    dq = hill[:, :2] - eq.positions[:, :2]
    return np.concatenate([dq.ravel(), hill[:, 3:5].ravel()])


@pytest.mark.parametrize("along_track", ["absolute", "relative"])
@pytest.mark.parametrize("seed", range(6))
def test_model_controller_certificate_agree(seed, along_track):
    rng = np.random.default_rng(seed)
    eq = random_formation(rng)
    N, n2 = eq.nsats, eq.n**2
    kp = rng.uniform(4.0, 30.0, size=N) * n2          # non-uniform gains (issue 13 gap)
    kd = rng.uniform(0.0, 2.0, size=N) * eq.n
    hill = np.zeros((N, 6))
    hill[:, :3] = eq.positions + rng.normal(size=(N, 3))
    hill[:, 3:] = rng.normal(size=(N, 3)) * 1e-3
    ref = hand_law(eq, kp, kd, along_track, hill)
    # scale of the terms summed: |kp| |dq| + |kd| |v|; rounding of a few products
    scale = kp.max() * np.abs(hill[:, :3] - eq.positions).max() + kd.max() * 1e-2
    atol = 1e-13 * scale

    # 1. the simulator's controller
    ctrl = PDController(kp, kd, along_track=along_track)
    ctrl.setup(SimContext(equilibrium=eq, n=eq.n))
    u_sim = ctrl.command(0.0, hill).thrust
    np.testing.assert_allclose(u_sim, ref, rtol=0, atol=atol)

    # 2. the linear model: A(kp, kd) - A(0, 0) is B K, acting on the in-plane state
    A, B = mx.inplane_matrices(eq, kp, kd, along_track)
    A0, _ = mx.inplane_matrices(eq, 0.0, 0.0, along_track)
    x = inplane_state(eq, hill)
    acc = ((A - A0) @ x)[2 * N:].reshape(N, 2)
    np.testing.assert_allclose(acc, ref[:, :2], rtol=0, atol=atol)

    # 3. the certificate's gain matrix, from masses and chains as a file stores them
    K = pd_gain_matrix(kp, kd, [c.tolist() for c in eq.chains()], eq.masses.tolist(),
                       along_track)
    np.testing.assert_allclose((K @ x).reshape(N, 2), ref[:, :2], rtol=0, atol=atol)


def test_relative_law_leaves_chain_drift_free():
    # a common along-track shift of a chain gets no restoring thrust (Eq. 28 variant);
    # a chain of one (an unlinked satellite) has nothing to be relative to
    eq = random_formation(np.random.default_rng(7))
    P = along_track_projector(eq.masses, eq.chains(), "relative")
    for c in eq.chains():
        shift = np.zeros(eq.nsats)
        shift[c] = 1.0
        np.testing.assert_allclose(P @ shift, 0.0, atol=1e-15)
        # mass-weighted centroid of each chain's projected errors is zero: no net thrust
        dy = np.random.default_rng(1).normal(size=eq.nsats)
        assert abs(eq.masses[c] @ (P @ dy)[c]) <= 1e-12 * eq.masses[c].sum()


def test_along_track_bad_input():
    with pytest.raises(mx.InputError, match=r"along_track = 'Relative': must be one of") as e:
        along_track_projector([1.0, 2.0], [[0, 1]], "Relative")
    assert e.value.field == "along_track"
    with pytest.raises(mx.InputError, match=r"chains: index 2 is not a satellite index 0\.\.1"):
        along_track_projector([1.0, 2.0], [[0, 2]], "relative")
    with pytest.raises(mx.InputError, match=r"needs the chains and masses") as e:
        pd_gain_matrix([1.0, 1.0], 0.0, along_track="relative")
    assert e.value.field == "chains"
    with pytest.raises(mx.InputError, match=r"along_track = 'sideways'"):
        PDController(1e-6, along_track="sideways")


def test_projector_default_is_the_absolute_law():
    # along_track defaults to "absolute": the identity, whatever the chains
    from momex_opt.linear import along_track_projector
    P = along_track_projector([1.0, 2.0, 3.0], [np.array([0, 1]), np.array([2])])
    np.testing.assert_array_equal(P, np.eye(3))


def test_projector_refuses_a_chain_index_outside_the_formation():
    from momex_opt.linear import along_track_projector
    for chains, bad in (([np.array([0, 5])], 5), ([np.array([-1, 0])], -1)):
        with pytest.raises(InputError, match=rf"^chains: index {bad} is not a satellite "
                                             r"index 0\.\.2$") as err:
            along_track_projector([1.0, 2.0, 3.0], chains, "relative")
        assert err.value.field == "chains"
