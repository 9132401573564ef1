"""The MPC's QP back ends and their checks (mutation survivors of issue 13,
momex_opt.mpc.solvers).

References: the objective 1/2 w'Pw + q'w recomputed in numpy from the returned w; the
constraints l <= C w <= u checked in numpy; the refusal messages and fields as the
docstrings state them; OSQP's own status words.
"""

import math

import numpy as np
import pytest

from momex_opt.exceptions import InputError
from momex_opt.mpc import QPSpec, compile_qp
from momex_opt.mpc.solvers import (DEFAULT_OSQP_OPTIONS, OSQP_SETTINGS, CasadiBackend,
                                   OSQPBackend, QPResult, _casadi_iterations, check_data,
                                   check_solver_options, osqp_status)

TIGHT = {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 100000, "polishing": True}


@pytest.fixture(scope="module")
def qp():
    rng = np.random.default_rng(11)
    nx, nu = 4, 3
    spec = QPSpec(A=np.eye(nx) + 0.1 * rng.normal(size=(nx, nx)), B=rng.normal(size=(nx, nu)),
                  horizon=3, Q=np.eye(nx), R=np.eye(nu), P=np.eye(nx),
                  thrust=np.arange(nu), nsats=1)
    return compile_qp(spec)


def _data(qp, scale=1.0, ubox=0.3):
    """x0 = scale (1, -1, 0.5, 0), input box |u| <= ubox."""
    nx, nu, H = qp.nx, qp.nu, qp.horizon
    p = np.zeros(qp.nparam)
    p[:nx] = scale * np.array([1.0, -1.0, 0.5, 0.0])
    off = nx + nx * (H + 1) + nu * H
    p[off:off + nu], p[off + nu:off + 2 * nu] = -ubox, ubox
    p[-1] = 1e30
    l, u = qp.bounds(p)
    return qp.q(p), l, u


def _objective(qp, q, w):
    return 0.5 * w @ (qp.P @ w) + q @ w


@pytest.mark.parametrize("backend", [OSQPBackend, CasadiBackend])
def test_backend_solution_is_feasible_and_its_objective_recomputed(qp, backend):
    q, l, u = _data(qp)
    b = backend(qp, dict(TIGHT) if backend is OSQPBackend else
                {k: v for k, v in TIGHT.items()})
    r = b.solve(q, l, u)
    assert r.status == "solved" and r.success and isinstance(r, QPResult)
    assert r.w.shape == (qp.nw,) and r.y.shape == (qp.C.shape[0],)
    Cw = qp.C @ r.w
    assert (Cw >= l - 1e-7).all() and (Cw <= u + 1e-7).all()
    assert (np.abs(qp.inputs(r.w)) >= 0.3 - 1e-6).any()        # the box is active
    assert r.objective == pytest.approx(_objective(qp, q, r.w), rel=1e-6)
    assert r.solve_time > 0
    if backend is OSQPBackend:
        assert r.iterations >= 1 and type(r.iterations) is int and r.message == "solved"
    else:
        assert r.iterations is None


@pytest.mark.parametrize("backend", [OSQPBackend, CasadiBackend])
def test_backends_agree_and_warm_start_from_a_solution(qp, backend):
    q, l, u = _data(qp)
    ref = OSQPBackend(qp, TIGHT).solve(q, l, u)
    b = backend(qp, TIGHT)
    r = b.solve(q, l, u, w0=ref.w, y0=ref.y)
    assert r.status == "solved"
    np.testing.assert_allclose(r.w, ref.w, atol=1e-6)
    if backend is OSQPBackend:       # started at the solution: a few iterations at most
        cold = OSQPBackend(qp, TIGHT).solve(q, l, u).iterations
        assert r.iterations < cold
        r2 = b.solve(q, l, u, w0=ref.w)             # primal only
        assert r2.status == "solved"


def test_osqp_max_iter_keeps_the_iterate_but_no_objective(qp):
    q, l, u = _data(qp)
    b = OSQPBackend(qp, {"max_iter": 1, "check_termination": 1})
    r = b.solve(q, l, u)
    assert r.status == "max_iter" and not r.success
    assert r.w.shape == (qp.nw,) and r.y.shape == (qp.C.shape[0],)
    assert math.isnan(r.objective) and r.iterations == 1
    assert r.message == "maximum iterations reached"


def test_osqp_backend_settings_are_the_defaults_overridden(qp):
    b = OSQPBackend(qp, {"max_iter": 17})
    assert b.options == dict(DEFAULT_OSQP_OPTIONS, max_iter=17)
    assert b.solver.settings.max_iter == 17
    assert b.solver.settings.eps_rel == DEFAULT_OSQP_OPTIONS["eps_rel"]
    assert OSQPBackend(qp, None).options == DEFAULT_OSQP_OPTIONS
    assert b.name == "osqp" and CasadiBackend.name == "casadi"


def test_osqp_eps_abs_per_solve(qp):
    q, l, u = _data(qp)
    b = OSQPBackend(qp, None)
    r = b.solve(q, l, u, eps_abs=1e-9)
    assert r.status == "solved" and b.solver.settings.eps_abs == 1e-9
    for bad in (math.nan, -1e-9, math.inf):
        r = b.solve(q, l, u, eps_abs=bad)
        assert r.status == "numerical_error" and r.w is None and r.iterations == 0
        assert r.message == f"absolute tolerance eps_abs = {bad!r} is not finite and >= 0"
        assert math.isnan(r.objective) and type(r.solve_time) is float
        assert 0 <= r.solve_time < 10 and r.y is None
    assert b.solve(q, l, u, eps_abs=0.0).status == "solved"      # 0 is allowed (eps_rel > 0)


def test_osqp_error_is_a_numerical_error_with_its_message(qp, monkeypatch):
    q, l, u = _data(qp)
    b = OSQPBackend(qp, None)

    def boom(**kw):
        raise ValueError("refused")

    monkeypatch.setattr(b.solver, "update", boom)
    r = b.solve(q, l, u)
    assert (r.status, r.w, r.y, r.iterations) == ("numerical_error", None, None, 0)
    assert r.message == "ValueError: refused" and math.isnan(r.objective)
    monkeypatch.setattr(b.solver, "update", lambda **kw: 3)
    r = b.solve(q, l, u)
    assert r.status == "numerical_error" and r.message == "osqp update() returned error code 3"


def test_casadi_backend_options(qp):
    b = CasadiBackend(qp, {"max_iter": 9, "warm_starting": True})
    q, l, u = _data(qp)
    r = b.solve(q, l, u)
    assert r.status in ("max_iter", "solved")
    # runtime error of the conic call: a numerical_error with CasADi's message
    r = b.solve(q[:-1], l, u)
    assert r.status == "numerical_error" and r.w is None and r.message


@pytest.mark.parametrize("name, index", [("q", 2), ("l", 0), ("u", 5), ("warm-start x", 1),
                                         ("warm-start y", 4)])
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_check_data_names_the_vector_and_entry(name, index, bad):
    v = {k: np.zeros(8) for k in ("q", "l", "u", "warm-start x", "warm-start y")}
    v["u"] += 1.0
    v[name][index] = bad
    if name == "l" and bad == math.inf:
        v[name][index] = -math.inf
        bad = -math.inf
    got = check_data(v["q"], v["l"], v["u"], v["warm-start x"], v["warm-start y"])
    assert got == f"QP data {name}[{index}] = {np.float64(bad)!r} is not finite"


def test_check_data_bounds_and_infinity():
    l, u = np.array([0.0, 2.0, -1e30]), np.array([1.0, 1.0, 1e30])
    assert check_data(np.zeros(3), l, u) == f"QP bounds l[1] = {l[1]!r} > u[1] = {u[1]!r}"
    l[1] = 1.0                                       # l == u: an equality row
    assert check_data(np.zeros(3), l, u) is None


def test_osqp_status_words():
    assert osqp_status("solved") == "solved"
    assert osqp_status("maximum iterations reached") == "max_iter"
    assert osqp_status("primal infeasible") == "infeasible"
    assert osqp_status("no such status") == "unknown"


@pytest.mark.parametrize("stats, count", [({"iter_count": -1}, None), ({}, None),
                                          ({"iter_count": 0}, 0), ({"iter_count": 12}, 12)])
def test_casadi_iterations(stats, count):
    assert _casadi_iterations(stats) == count


def test_solver_options_are_converted_to_osqp_types():
    out = check_solver_options({"max_iter": np.int64(7), "polishing": np.bool_(True),
                                "eps_abs": 1, "rho": np.float32(0.5)})
    assert out == {"max_iter": 7, "polishing": True, "eps_abs": 1.0, "rho": 0.5}
    assert [type(out[k]) for k in ("max_iter", "polishing", "eps_abs", "rho")] == \
        [int, bool, float, float]
    assert check_solver_options(None) == {} and check_solver_options({}) == {}
    opts = {"max_iter": 5}
    assert check_solver_options(opts) is not opts


@pytest.mark.parametrize("options", [[("max_iter", 1)], {1: 2}, "max_iter=1"])
def test_solver_options_must_be_a_dict_of_names(options):
    with pytest.raises(InputError) as e:
        check_solver_options(options)
    assert e.value.field == "solver_options"
    assert str(e.value).startswith(f"solver_options = {options!r}: must be a dict of OSQP "
                                   f"settings")


def test_unknown_setting_lists_the_known_ones():
    with pytest.raises(InputError) as e:
        check_solver_options({"max_itr": 1})
    assert str(e.value).startswith("solver_options['max_itr']: not a known OSQP setting; "
                                   "known: " + ", ".join(sorted(OSQP_SETTINGS)))
    assert "adaptive_rho, adaptive_rho_fraction" in str(e.value)


def test_both_tolerances_zero_message():
    with pytest.raises(InputError) as e:
        check_solver_options({"eps_abs": 0, "eps_rel": 0.0})
    assert str(e.value).startswith("solver_options: eps_abs = eps_rel = 0: OSQP cannot "
                                   "terminate; at least one tolerance must be > 0")
    assert e.value.field == "solver_options"
    assert check_solver_options({"eps_abs": 0.0}) == {"eps_abs": 0.0}   # eps_rel default


def test_casadi_unsupported_settings_only_for_casadi():
    for key, value in (("time_limit", 1.0), ("check_dualgap", True),
                       ("adaptive_rho_fraction", 0.5)):
        assert check_solver_options({key: value}, "osqp") == {key: value}
        with pytest.raises(InputError) as e:
            check_solver_options({key: value}, "casadi")
        assert str(e.value).startswith(f"solver_options[{key!r}]: not an option of CasADi's "
                                       f"osqp interface (solver='casadi'); use solver='osqp'")


@pytest.mark.parametrize("key, good, bad, what", [
    ("max_iter", 1, 0, "an integer, in 1..1000000 (one QP a control step)"),
    ("max_iter", 1_000_000, 1_000_001, "an integer, in 1..1000000 (one QP a control step)"),
    ("scaling", 0, -1, "an integer, >= 0 (iterations; 0 = off)"),
    ("alpha", 1.999, 2.0, "a finite number, in (0, 2)"),
    ("alpha", 1e-9, 0.0, "a finite number, in (0, 2)"),
    ("adaptive_rho_fraction", 1.0, 1.0001, "a finite number, in (0, 1]"),
    ("adaptive_rho_tolerance", 1.0, 0.999, "a finite number, >= 1"),
    ("rho", 1e-12, 0.0, "a finite number, > 0"),
    ("eps_abs", 0.0, -1e-300, "a finite number, >= 0 (eps_abs and eps_rel not both 0)"),
    ("verbose", False, 0, "a bool, true or false"),
    ("check_termination", 0, 1.0, "an integer, >= 0 (0 = only at max_iter)"),
    ("time_limit", 1e-3, math.inf, "a finite number, > 0 (s)"),
])
def test_setting_rules_on_both_sides(key, good, bad, what):
    assert key in check_solver_options({key: good})
    with pytest.raises(InputError) as e:
        check_solver_options({key: bad})
    assert str(e.value) .startswith(f"solver_options[{key!r}] = {bad!r}: must be {what}")
    assert e.value.field == "solver_options"


@pytest.mark.parametrize("backend", [OSQPBackend, CasadiBackend])
@pytest.mark.parametrize("what", ["q", "w0", "y0"])
def test_both_backends_refuse_non_finite_data_unsolved(qp, backend, what):
    q, l, u = _data(qp)
    w0, y0 = np.zeros(qp.nw), np.zeros(qp.C.shape[0])
    args = {"q": q.copy(), "w0": w0, "y0": y0}
    args[what][1] = math.nan
    r = backend(qp, None).solve(args["q"], l, u, args["w0"], args["y0"])
    name = {"q": "q", "w0": "warm-start x", "y0": "warm-start y"}[what]
    assert (r.status, r.w, r.y, r.iterations) == ("numerical_error", None, None, 0)
    assert r.message == f"QP data {name}[1] = {np.float64(math.nan)!r} is not finite"
    assert math.isnan(r.objective) and 0 <= r.solve_time < 10


class _FakeConic:
    """Stands in for casadi.conic: records the call, returns what it is told."""

    def __init__(self, nw, nc, stats, raise_error=None):
        self.nw, self.nc, self._stats, self.raise_error, self.kwargs = nw, nc, stats, \
            raise_error, None

    def __call__(self, **kw):
        self.kwargs = kw
        if self.raise_error:
            raise RuntimeError(self.raise_error)
        return {"x": np.arange(self.nw, dtype=float), "lam_a": -np.arange(self.nc, dtype=float),
                "cost": 2.5}

    def stats(self):
        return dict(self._stats)


@pytest.mark.parametrize("stats, status, kept, cost", [
    ({"return_status": "solved", "success": True, "iter_count": 7}, "solved", True, 2.5),
    ({"return_status": "something new", "success": True}, "solved", True, 2.5),
    ({"return_status": "something new", "success": False}, "unknown", False, None),
    ({"success": False}, "unknown", False, None),
    ({"return_status": "solved inaccurate", "success": False}, "solved_inaccurate", True, None),
    ({"return_status": "maximum iterations reached", "success": False}, "max_iter", True, None),
    ({"return_status": "primal infeasible", "success": False}, "infeasible", False, None),
])
def test_casadi_result_from_its_stats(qp, monkeypatch, stats, status, kept, cost):
    b = CasadiBackend(qp, None)
    nc = qp.C.shape[0]
    fake = _FakeConic(qp.nw, nc, stats)
    monkeypatch.setattr(b, "solver", fake)
    q, l, u = _data(qp)
    l[-1], u[-1] = -1e30, 1e30                   # an unbounded row (qp.INF)
    w0, y0 = np.full(qp.nw, 0.5), np.full(nc, -0.25)
    r = b.solve(q, l, u, w0, y0)
    assert r.status == status
    if kept:
        np.testing.assert_array_equal(r.w, np.arange(qp.nw))
        np.testing.assert_array_equal(r.y, -np.arange(nc))
    else:
        assert r.w is None and r.y is None
    assert r.objective == cost if cost is not None else math.isnan(r.objective)
    assert r.iterations == stats.get("iter_count")
    assert r.message == stats.get("return_status", "")
    assert 0 <= r.solve_time < 10
    kw = fake.kwargs
    assert set(kw) == {"h", "g", "a", "lba", "uba", "x0", "lam_a0"}
    np.testing.assert_array_equal(kw["g"], q)
    np.testing.assert_array_equal(kw["lba"], np.maximum(l, -1e20))
    np.testing.assert_array_equal(kw["uba"], np.minimum(u, 1e20))
    assert kw["lba"].min() == -1e20 and kw["uba"].max() == 1e20       # OSQP's 1e30 clipped
    np.testing.assert_array_equal(kw["x0"], w0)
    np.testing.assert_array_equal(kw["lam_a0"], y0)
    r = b.solve(q, l, u)                                            # cold: no warm start
    assert set(fake.kwargs) == {"h", "g", "a", "lba", "uba"}


def test_casadi_runtime_error_is_a_numerical_error(qp, monkeypatch):
    b = CasadiBackend(qp, None)
    monkeypatch.setattr(b, "solver", _FakeConic(qp.nw, qp.C.shape[0], {}, "conic failed"))
    q, l, u = _data(qp)
    r = b.solve(q, l, u)
    assert (r.status, r.w, r.y, r.iterations, r.message) == \
        ("numerical_error", None, None, 0, "conic failed")
    assert math.isnan(r.objective) and 0 <= r.solve_time < 10


class _FakeOSQPResult:
    def __init__(self, status, nw, nc):
        self.x, self.y = np.arange(nw, dtype=float), -np.arange(nc, dtype=float)
        self.info = type("info", (), {"status": status, "iter": 42, "obj_val": 1.25})()


@pytest.mark.parametrize("raw, status, kept", [
    ("solved", "solved", True), ("solved inaccurate", "solved_inaccurate", True),
    ("maximum iterations reached", "max_iter", True), ("primal infeasible", "infeasible", False),
    ("dual infeasible", "unbounded", False), ("no such status", "unknown", False)])
def test_osqp_result_from_its_info(qp, monkeypatch, raw, status, kept):
    b = OSQPBackend(qp, None)
    nc = qp.C.shape[0]
    monkeypatch.setattr(b.solver, "solve", lambda raise_error: _FakeOSQPResult(raw, qp.nw, nc))
    q, l, u = _data(qp)
    r = b.solve(q, l, u)
    assert r.status == status and r.iterations == 42 and r.message == raw
    if kept:
        np.testing.assert_array_equal(r.w, np.arange(qp.nw))
        np.testing.assert_array_equal(r.y, -np.arange(nc))
    else:
        assert r.w is None and r.y is None
    assert r.objective == 1.25 if status == "solved" else math.isnan(r.objective)
    assert 0 <= r.solve_time < 10


def test_osqp_is_asked_not_to_raise(qp, monkeypatch):
    b = OSQPBackend(qp, None)
    seen = {}
    real = b.solver.solve

    def solve(**kw):
        seen.update(kw)
        return real(**kw)

    monkeypatch.setattr(b.solver, "solve", solve)
    q, l, u = _data(qp)
    b.solve(q, l, u)
    assert seen == {"raise_error": False}


def test_casadi_conic_is_built_with_the_documented_options(qp, monkeypatch):
    """OSQP's settings over the defaults, minus the warm-start switches (CasADi warm
    starts through its own options), quiet, no exception on failure."""
    import casadi

    seen = []
    real = casadi.conic

    def conic(*args):
        seen.append(args)
        return real(*args)

    monkeypatch.setattr(casadi, "conic", conic)
    b = CasadiBackend(qp, {"max_iter": 33, "warm_starting": True, "warm_start": True,
                           "verbose": True})
    ((name, plugin, sparsity, opts),) = seen
    assert (name, plugin) == ("mpc_qp", "osqp") and b.solver.name() == "mpc_qp"
    osqp_opts = {k: v for k, v in DEFAULT_OSQP_OPTIONS.items() if k != "warm_starting"}
    osqp_opts.update(max_iter=33, verbose=False)
    assert opts == {"osqp": osqp_opts, "error_on_fail": False, "warm_start_primal": True,
                    "warm_start_dual": True, "verbose": False, "print_time": False}
    assert sparsity["h"] == b.P.sparsity() and sparsity["a"] == b.C.sparsity()
    np.testing.assert_array_equal(np.array(b.P), qp.P.toarray())
    np.testing.assert_array_equal(np.array(b.C), qp.C.toarray())
    assert b.qp is qp
