"""Last mutation survivors of momex_opt.mpc.comparison.plot (issue 13), killed by hand
(MUTANT_UNDER_TEST) after the final scored run: the quick-run note's font size and a
figure drawn without warnings."""

import warnings

import matplotlib

from momex_opt.mpc.comparison import MPCComparison

ROWS = [{"case": "c", "law": "PD 4 n^2", "kind": "pd", "delta_v_per_orbit_m_s": 2e-3,
         "peak_inplane_m": 0.5},
        {"case": "c", "law": "MPC L1", "kind": "mpc", "delta_v_per_orbit_m_s": 1e-3,
         "peak_inplane_m": 0.25}]


def test_quick_note_is_small_print_and_the_figure_draws_without_warnings():
    c = MPCComparison(rows=ROWS, results={}, settings={
        "orbits": 1.0, "j2": True, "thrust_max_m_s2": 3e-5, "quick": True,
        "skipped": "the 10-orbit runs"})
    with warnings.catch_warnings():
        warnings.simplefilter("error")               # e.g. grid(False, alpha=...) warns
        fig = c.plot()
    assert fig._suptitle.get_text() == "quick run: the 10-orbit runs"
    assert fig._suptitle.get_fontsize() == 8
    matplotlib.pyplot.close(fig)


def test_osqp_update_code_zero_is_success_any_other_is_refused(monkeypatch):
    """osqp's update() returns None (osqp 1.x) or an error code, 0 meaning success."""
    import numpy as np

    from momex_opt.mpc import QPSpec, compile_qp
    from momex_opt.mpc.solvers import OSQPBackend

    qp = compile_qp(QPSpec(A=np.eye(2), B=np.eye(2), horizon=2, Q=np.eye(2), R=np.eye(2),
                           P=None, thrust=np.arange(2), nsats=1))
    b = OSQPBackend(qp, None)
    p = np.zeros(qp.nparam)
    p[:2] = [1.0, -1.0]
    p[-5:-1] = [-1e30, -1e30, 1e30, 1e30]
    l, u = qp.bounds(p)
    real = b.solver.update
    for code, refused in ((0, False), (np.int32(0), False), (1, True), (-2, True)):
        def update(real=real, code=code, **kw):
            real(**kw)
            return code
        monkeypatch.setattr(b.solver, "update", update)
        r = b.solve(qp.q(p), l, u)
        if refused:
            assert r.status == "numerical_error"
            assert r.message == f"osqp update() returned error code {int(code)}"
        else:
            assert r.status == "solved"


def test_osqp_primal_warm_start_and_the_time_of_a_failed_call(monkeypatch):
    import math

    import numpy as np

    from momex_opt.mpc import QPSpec, compile_qp
    from momex_opt.mpc.solvers import OSQPBackend

    rng = np.random.default_rng(11)
    qp = compile_qp(QPSpec(A=np.eye(4) + 0.1 * rng.normal(size=(4, 4)),
                           B=rng.normal(size=(4, 3)), horizon=3, Q=np.eye(4), R=np.eye(3),
                           P=np.eye(4), thrust=np.arange(3), nsats=1))
    p = np.zeros(qp.nparam)
    p[:4] = [1.0, -1.0, 0.5, 0.0]
    p[-7:-4], p[-4:-1], p[-1] = -0.3, 0.3, 1e30
    l, u = qp.bounds(p)
    tight = {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 100000}
    ref = OSQPBackend(qp, tight).solve(qp.q(p), l, u)
    w = OSQPBackend(qp, tight)
    calls = []
    real = w.solver.warm_start

    def spy(**kw):
        calls.append(kw)
        return real(**kw)

    monkeypatch.setattr(w.solver, "warm_start", spy)
    assert w.solve(qp.q(p), l, u, w0=ref.w).status == "solved"      # primal only
    assert w.solve(qp.q(p), l, u, w0=ref.w, y0=ref.y).status == "solved"
    assert w.solve(qp.q(p), l, u).status == "solved"                  # cold: no call
    assert [sorted(c) for c in calls] == [["x"], ["x", "y"]]
    np.testing.assert_array_equal(calls[0]["x"], ref.w)
    np.testing.assert_array_equal(calls[1]["x"], ref.w)
    np.testing.assert_array_equal(calls[1]["y"], ref.y)
    b = OSQPBackend(qp, None)

    def boom(**kw):
        raise ValueError("refused")

    monkeypatch.setattr(b.solver, "update", boom)
    r = b.solve(qp.q(p), l, u)
    assert r.status == "numerical_error" and math.isnan(r.objective)
    assert type(r.solve_time) is float and 0 <= r.solve_time < 10
