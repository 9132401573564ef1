"""MPCController.command: the step index, the warm start, the fallback's clipping and
the command it returns (mutation survivors of issue 13, momex_opt.mpc.controller).

References: the LQR law -K x clipped here by hand (per-axis box, or the in-plane vector
scaled onto the circle of the bound), the shifted solution built here from the
documented layout of w, the reference sample t0 + k dt.
"""

import math

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.mpc import MPCController, state_vector
from momex_opt.sim import SimContext

ORBIT = mx.Orbit(radius=6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
DT = 60.0


def hill(dy=0.5, dz=0.0):
    h = np.zeros((2, 6))
    h[:, :3] = PAIR.positions
    h[0, 1] += dy
    h[1, 2] += dz
    return h


def _shifted(w, nx, H, blocks):
    """x_1..x_H, x_H; then each per-step block (width b) shifted the same way."""
    out = w.copy()
    X = w[:(H + 1) * nx].reshape(H + 1, nx)
    out[:(H + 1) * nx] = np.vstack([X[1:], X[-1:]]).ravel()
    off = (H + 1) * nx
    for b in blocks:
        blk = w[off:off + b * H].reshape(H, b)
        out[off:off + b * H] = np.vstack([blk[1:], blk[-1:]]).ravel()
        off += b * H
    return out


@pytest.mark.parametrize("kw, blocks", [({}, [6]), ({"cost": "l1"}, [6, 6]),
                                        ({"deadband": 0.1}, [6, 6]),
                                        ({"cost": "l1", "deadband": 0.1, "solver_options": {"max_iter": 100000}},
                                         [6, 6, 6])])
def test_warm_start_is_the_solution_shifted_by_one_step(kw, blocks):
    H = 4
    c = MPCController(PAIR, DT, horizon=H, **kw)
    c.setup(SimContext(equilibrium=PAIR, n=PAIR.n, control_period=DT))
    c.command(0.0, hill())
    w = c.last_result.w
    assert w.size == 12 * (H + 1) + sum(blocks) * H
    np.testing.assert_array_equal(c._warm[0], _shifted(w, 12, H, blocks))
    np.testing.assert_array_equal(c._warm[1], c.last_result.y)
    # a failed step shifts the warm start again (the plan ages by one step)
    c.backend.solver.update_settings(max_iter=1)
    c.command(DT, hill())
    np.testing.assert_array_equal(c._warm[0], _shifted(_shifted(w, 12, H, blocks), 12, H,
                                                       blocks))


def test_step_index_counts_samples_from_the_run_start():
    """A reference that jumps at each sample: the command at t0 + 2 dt (+ jitter) tracks
    sample 2 (the same move as solve(x, 2) from a cold start)."""
    K, H = 6, 5
    xr = np.zeros((K, 12))
    xr[:, 1] = 0.2 * np.arange(K) ** 2                  # satellite 0 along-track, m
    c = MPCController(PAIR, DT, horizon=H, reference=xr, solver_options={
        "eps_abs": 1e-12, "eps_rel": 1e-10, "max_iter": 100000})
    t0 = 100.0
    x = state_vector(PAIR, hill(0.0))
    moves = {}
    for k in (1, 2, 3):
        ref = MPCController(PAIR, DT, horizon=H, reference=xr, solver_options={
            "eps_abs": 1e-12, "eps_rel": 1e-10, "max_iter": 100000})
        moves[k] = ref.first_input(ref.solve(x, k))
    c.setup(SimContext(equilibrium=PAIR, n=PAIR.n, t0=t0, control_period=DT))
    assert c.t0 == t0
    cmd = c.command(t0 + 2 * DT + 0.4 * DT, hill(0.0))          # rounds to k = 2
    u = c.first_input(c.last_result)
    scale = np.abs(moves[2]).max()
    np.testing.assert_allclose(u, moves[2], atol=1e-6 * scale)
    assert np.abs(moves[1] - moves[2]).max() > 1e-3 * scale
    assert np.abs(moves[3] - moves[2]).max() > 1e-3 * scale
    np.testing.assert_array_equal(cmd.thrust[:, :2].ravel(), u[:4])
    np.testing.assert_array_equal(cmd.thrust[:, 2], u[4:])
    assert c.log.t == [t0 + 2.4 * DT]
    # before t0 the index is 0, not negative
    c.setup(SimContext(equilibrium=PAIR, n=PAIR.n, t0=t0, control_period=DT))
    c.command(t0 - DT, hill(0.0))
    ref0 = MPCController(PAIR, DT, horizon=H, reference=xr, solver_options={
        "eps_abs": 1e-12, "eps_rel": 1e-10, "max_iter": 100000})
    np.testing.assert_allclose(c.first_input(c.last_result), ref0.first_input(ref0.solve(x, 0)),
                               atol=1e-6 * scale)


def test_lqr_fallback_clipped_per_axis_and_on_the_circle():
    T = 1e-7
    x = state_vector(PAIR, hill(5.0, 3.0))
    for norm in ("axis", "euclidean"):
        c = MPCController(PAIR, DT, horizon=3, thrust_max=T, thrust_norm=norm)
        u = -c.K @ x
        assert np.abs(u).max() > 10 * T                       # far outside the bound
        got = c.lqr_input(x)
        if norm == "axis":
            want = np.clip(u, -T, T)
        else:
            r = T / math.sqrt(2)                              # in-plane and |u_z| share T
            want = u.copy()
            for i in range(2):
                v = u[2 * i:2 * i + 2]
                if np.linalg.norm(v) > r:
                    want[2 * i:2 * i + 2] = v * r / np.linalg.norm(v)
            want[4:] = np.clip(u[4:], -r, r)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-24)
    # a state the bound does not touch is not changed
    small = state_vector(PAIR, hill(1e-6, 0.0))
    np.testing.assert_allclose(c.lqr_input(small), -c.K @ small, rtol=1e-12)


def test_lqr_fallback_with_alpha_control_commands_forces():
    c = MPCController(PAIR, DT, horizon=3, alpha_control=True, fallback="lqr",
                      solver_options={"max_iter": 1})
    c.setup(SimContext(equilibrium=PAIR, n=PAIR.n, control_period=DT))
    h = hill(0.2, 0.3)
    cmd = c.command(0.0, h)
    x = state_vector(PAIR, h)
    u = -c.K @ x
    u[4:] = np.maximum(u[4:], -PAIR.alpha)                   # alpha >= 0
    assert c.log.action == ["lqr"]
    np.testing.assert_allclose(cmd.thrust[:, :2].ravel(), u[:4], rtol=1e-12)
    assert (cmd.thrust[:, 2] == 0).all()
    np.testing.assert_allclose(cmd.alpha, PAIR.alpha + u[4:], rtol=1e-12)
