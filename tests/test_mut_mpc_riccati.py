"""The MPC design's acceptance rules, each at both sides of its threshold (mutants of the
thirteenth pass, docs/mutation_report.md): a Riccati solution is used only if it is
positive semidefinite to 1e-9 of its largest entry and its closed loop does not grow
(spectral radius <= 1 + 1e-9); with ``alpha_control`` some link must move z, read in the
model's scaled units (the z rows of B at least 1e-12 of its largest entry); the warm
start of the reconfiguration optimizer is solved to the loose tolerance WARM_TOL."""

import sys

import numpy as np
import pytest

import control

import momex_opt as mx
from momex_opt.mpc import MPCController
from momex_opt.mpc import model as mpc_model

ORBIT = mx.Orbit(radius=6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
DT = 60.0
REAL_DLQR = control.dlqr


def _design(ctrl):
    m = ctrl.model
    return REAL_DLQR(m.A, m.B, ctrl.Q * np.outer(m.Sx, m.Sx), ctrl.R * np.outer(m.Su, m.Su))


def _patched_dlqr(monkeypatch, K=None, P=None):
    def dlqr(A, B, Q, R):
        K0, P0, E0 = REAL_DLQR(A, B, Q, R)
        return (K0 if K is None else K), (P0 if P is None else P), E0

    monkeypatch.setattr(control, "dlqr", dlqr)


def _with_smallest_eigenvalue(P, rel, scale):
    """``scale * P`` with its smallest eigenvalue moved to ``rel`` times the largest
    entry of the result (one fixed-point pass, to ~1e-6 of ``rel``)."""
    P = scale * 0.5 * (P + P.T)
    w, V = np.linalg.eigh(P)
    for _ in range(3):
        w[0] = rel * np.abs(V @ np.diag(w) @ V.T).max()
    return V @ np.diag(w) @ V.T


@pytest.mark.parametrize("scale", [1.0, 1e-10])      # largest entry ~5e8, and ~0.05
def test_riccati_solution_is_psd_to_1e_9_of_its_largest_entry(monkeypatch, scale):
    ref = MPCController(PAIR, DT, horizon=2)
    _, P0, _ = _design(ref)
    for rel, accepted in ((-0.5e-9, True), (-2e-9, False)):
        P = _with_smallest_eigenvalue(np.asarray(P0), rel, scale)
        lo = np.linalg.eigvalsh(P).min()
        assert lo / np.abs(P).max() == pytest.approx(rel, rel=1e-3)
        _patched_dlqr(monkeypatch, P=P)
        if accepted:
            ctrl = MPCController(PAIR, DT, horizon=2)
            assert np.array_equal(ctrl.spec.P, P)
        else:
            with pytest.raises(mx.InputError) as e:
                MPCController(PAIR, DT, horizon=2)
            assert e.value.field == "Q"
            assert (f"dlqr returned a Riccati solution with smallest eigenvalue {lo:.3g} "
                    f"and a closed loop of spectral radius") in str(e.value)


def test_a_growing_closed_loop_is_refused_with_its_spectral_radius(monkeypatch):
    # K = 0 leaves the open loop, whose in-plane mode grows by 1.078 a 60 s step: inside
    # (1 + 1e-9, 2], so a looser bound would take it
    ref = MPCController(PAIR, DT, horizon=2)
    rho = float(np.abs(np.linalg.eigvals(ref.model.A)).max())
    assert 1.05 < rho < 1.1
    K0, _, _ = _design(ref)
    _patched_dlqr(monkeypatch, K=np.zeros_like(np.asarray(K0)))
    with pytest.raises(mx.InputError) as e:
        MPCController(PAIR, DT, horizon=2)
    assert e.value.field == "Q"
    assert f"closed loop of spectral radius {rho:.6g}: not a stabilizing solution" in str(e.value)


@pytest.mark.parametrize("ratio, accepted", [(2e-12, True), (0.5e-12, False)])
def test_z_authority_of_the_links_is_read_in_scaled_units(monkeypatch, ratio, accepted):
    # the z rows of the link columns of the continuous B, set to `ratio` times the
    # largest entry of B in the model's scaled units (B Su / Sx): the rule's threshold is
    # 1e-12 there. Only _check_z_inputs sees the edited B; the design uses the true one
    ref = MPCController(PAIR, DT, horizon=2, alpha_control=True)
    Su, Sx, N = ref.model.Su, ref.model.Sx, PAIR.nsats
    real = mpc_model.continuous_matrices

    def edited(eq, alpha_control):
        A, B = real(eq, alpha_control)
        if "_check_z_inputs" not in sys._getframe(1).f_code.co_name:
            return A, B
        Bs = B * (Su[None, :] / Sx[:, None])
        z = Bs[4 * N:, 2 * N:].copy()
        Bs[4 * N:, 2 * N:] = 0.0
        big = np.abs(Bs).max()                         # the thrust columns
        assert np.abs(z).max() > 1e-3 * big            # a z-axis chain: links move z
        Bs[4 * N:, 2 * N:] = z * (ratio * big / np.abs(z).max())
        assert np.abs(Bs).max() == big
        return A, Bs / (Su[None, :] / Sx[:, None])

    monkeypatch.setattr(mpc_model, "continuous_matrices", edited)
    if accepted:
        MPCController(PAIR, DT, horizon=2, alpha_control=True)
    else:
        with pytest.raises(mx.InputError, match="no link can move z") as e:
            MPCController(PAIR, DT, horizon=2, alpha_control=True)
        assert e.value.field == "alpha_control"


def test_warm_start_is_solved_to_the_loose_tolerance(monkeypatch):
    # the frozen-stiffness warm start runs with feas_tol and tol raised to WARM_TOL (the
    # exact stage starts from defects of ~1e-1 anyway), the exact stage with the user's
    from momex_opt.ocp import api
    from momex_opt.ocp.scp import ScpOptions

    seen = []
    real = api.run_scp

    def spy(tr, X, U, options, progress):
        seen.append((options.feas_tol, options.tol, options.trust_radius))
        return real(tr, X, U, options, progress)

    monkeypatch.setattr(api, "run_scp", spy)
    a = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
    b = mx.chain_equilibrium([1000.0, 100.0], [150.0], ORBIT, y=10.0)
    prob = mx.ReconfigurationProblem(a, b, ORBIT.period, intervals=12, min_distance=5.0)
    default = ScpOptions()
    api.solve_reconfiguration(prob)
    assert len(seen) == 2
    assert seen[0] == (max(default.feas_tol, api.WARM_TOL), max(default.tol, api.WARM_TOL),
                       10.0)
    assert api.WARM_TOL == 1e-3 and seen[0][0] == 1e-3
    assert seen[1][:2] == (default.feas_tol, default.tol)


def _diagnosis(Qs, Rs):
    ctrl = MPCController(PAIR, DT, horizon=2)
    return ctrl._lqr_failure(Qs, Rs, RuntimeError("no finite solution"))


def test_weight_rules_hold_at_their_bounds():
    # the diagnosis of a failed design (well-sampled dt): R's scaled eigenvalues may
    # spread by WEIGHT_RANGE = 1e12 and R's size may be 1/WEIGHT_RANGE .. WEIGHT_RANGE
    # times Q's, both bounds included; only beyond them is R named, else Q
    from momex_opt.mpc.controller import WEIGHT_RANGE
    assert WEIGHT_RANGE == 1e12
    lo = 1.0 / WEIGHT_RANGE
    cases = [((1.0, WEIGHT_RANGE), 1.0, "Q"),            # spread and size at the bound
             ((1.0, 2 * WEIGHT_RANGE), 1.0, "R"),        # spread beyond it
             ((lo, lo), 1.0, "Q"),                       # size at the lower bound
             ((lo / 2, lo / 2), 1.0, "R"),
             ((1.0, 1.0), 1.0 / WEIGHT_RANGE, "Q"),      # R = 1e12 Q: at the upper bound
             ((1.0, 1.0), 0.5 / WEIGHT_RANGE, "R")]
    for r, q, field in cases:
        Rs, Qs = np.diag(r), q * np.eye(2)
        assert tuple(np.linalg.eigvalsh(Rs)) == r               # exact on a diagonal
        assert np.abs(np.linalg.eigvalsh(Qs)).max() == q
        err = _diagnosis(Qs, Rs)
        assert err.field == field, (r, q, str(err))
