"""Huge integers and floats (10**400, 10**5000, 2**64 - 1, 1e308) in the campaign,
certify, section5, MPC-comparison and frame code: each is refused with the package's
own error, naming the field, before anything runs (a red-team probe found
ValueError "Exceeds the limit (4300 digits)", OverflowError, TypeError and
LinAlgError instead). The largest accepted value of each new limit is accepted.

Everything here is fast: no campaign is flown, no simulation longer than 0.05 orbit,
no LMI larger than the 8-state two-craft model.
"""

import math
from pathlib import Path

import numpy as np
import pytest

from momex_opt import Orbit, chain_equilibrium
from momex_opt.campaign import Campaign, wilson_interval
from momex_opt.campaign import execute
from momex_opt.campaign.spec import MAX_RUNS, MAX_SEED
from momex_opt.certify import (Certificate, certify, certify_model, min_certified_gain,
                               synthesize_gains)
from momex_opt.certify import lmi
from momex_opt.certify.api import MAX_GAIN_ND
from momex_opt.exceptions import (CertificateError, InputError, NotCertifiable,
                                  ProblemFileError)
from momex_opt.mpc.comparison import _case, compare_mpc_pd
from momex_opt import section5
from momex_opt.section5 import (MAX_ITERATIONS, eq45_case, inclination_study,
                                j2_gain_study, nonlinear_critical_gain)
from momex_opt.sim.frames import hill_to_eci, reference_initial_state

ROOT = Path(__file__).resolve().parents[1]
EQ45 = ROOT / "problems" / "eq45_two_craft.toml"

H = 10**5000            # str() refuses it (more than 4300 digits)
NH = -10**5000
B400 = 10**400          # too large for a float
U64MAX = np.uint64(2**64 - 1)
HBITS = H.bit_length()  # 16610


def _id(v):
    """Test ids: pytest would str() a 5000-digit parameter (ValueError)."""
    if isinstance(v, int) and not isinstance(v, bool) and v.bit_length() > 200:
        return f"{'-' if v < 0 else ''}int{v.bit_length()}b"
    return None


def campaign(**kw):
    args = dict(problem=EQ45, runs=2, seed=1, orbits=0.1, j2=False,
                controller={"kind": "pd", "kp_n2": 6.0})
    args.update(kw)
    return Campaign(**args)


def refused(exc, fn, *args, **kw):
    with pytest.raises(exc) as e:
        fn(*args, **kw)
    return e.value


@pytest.fixture(scope="module")
def pair():
    return chain_equilibrium([1.0, 1.0], [10.0], Orbit(6800e3))


# ------------------------------------------------------------- campaign/spec.py
def test_campaign_runs_huge_negative_named():
    e = refused(InputError, campaign, runs=NH)
    assert e.field == "runs"
    assert str(e) == f"runs = <a negative integer of {HBITS} bits>: must be >= 1"


def test_campaign_seed_huge_negative_named():
    e = refused(InputError, campaign, seed=NH)
    assert e.field == "seed"
    assert str(e) == f"seed = <a negative integer of {HBITS} bits>: must be >= 0"


@pytest.mark.parametrize("seed", [MAX_SEED + 1, B400, H], ids=_id)
def test_campaign_seed_above_128_bits_refused(seed):
    e = refused(InputError, campaign, seed=seed)
    assert e.field == "seed"
    assert "must be <= MAX_SEED = 2**128 - 1" in str(e)


def test_campaign_largest_seed_is_stored_and_printed():
    c = campaign(seed=MAX_SEED)
    assert c.seed == MAX_SEED == 2**128 - 1
    assert f"seed={MAX_SEED}" in repr(c)
    assert len(c.spec_hash) == 64          # json.dumps of the spec works
    assert c.to_dict()["seed"] == MAX_SEED


@pytest.mark.parametrize("block_size, rule", [(NH, "must be >= 1"),
                                              (MAX_RUNS + 1, "must be <= MAX_RUNS"),
                                              (H, "must be <= MAX_RUNS")], ids=_id)
def test_campaign_block_size_bounds(block_size, rule):
    e = refused(InputError, campaign, block_size=block_size)
    assert e.field == "block_size"
    assert str(e).startswith("block_size = ") and rule in str(e)


def test_campaign_largest_block_size_accepted():
    c = campaign(block_size=MAX_RUNS)
    assert c.block_size == MAX_RUNS
    assert len(c.spec_hash) == 64


@pytest.mark.parametrize("index", [H, NH], ids=_id)
@pytest.mark.parametrize("method", ["split", "run_one"], ids=_id)
def test_campaign_huge_index_named(index, method):
    c = campaign()
    e = refused(InputError, getattr(c, method), index)
    assert e.field == "index"
    assert "integer of 16610 bits>: must be in 0..1" in str(e)


def test_campaign_list_holding_a_huge_int_named():
    e = refused(InputError, campaign, dispersions={"initial_sigma": [H] * 7})
    assert e.field == "initial_sigma"
    assert str(e).startswith("initial_sigma = <a list that cannot be printed>: must be 6 standard deviations")


def _campaign_file(tmp_path, seed):
    """A small campaign file whose seed is written as ``seed`` (TOML text)."""
    f = tmp_path / "c.toml"
    f.write_text(f'[campaign]\nproblem = "{EQ45}"\nruns = 2\nseed = {seed}\norbits = 0.1\n'
                 f'j2 = false\n\n[controller]\nkind = "pd"\nkp_n2 = 6.0\n', encoding="utf-8")
    return f


def test_campaign_file_with_a_5000_digit_integer(tmp_path):
    f = _campaign_file(tmp_path, "1" + "0" * 5000)
    e = refused(ProblemFileError, Campaign.from_toml, f)
    assert e.field == "path"
    assert str(e).startswith(f"{f}: cannot be read: an integer of more than")


def test_campaign_file_with_a_400_digit_seed(tmp_path):
    f = _campaign_file(tmp_path, B400)
    e = refused(ProblemFileError, Campaign.from_toml, f)
    assert e.field == "campaign.seed"
    assert "campaign.seed = <an integer of 1329 bits>: must be <= MAX_SEED" in str(e)


# ------------------------------------------------------------- campaign/result.py
@pytest.mark.parametrize("k, n", [(H, 10), (NH, 10), (3, NH)], ids=_id)
def test_wilson_interval_huge_counts_named(k, n):
    e = refused(InputError, wilson_interval, k, n)
    assert e.field == "k"
    assert "integer of 16610 bits>" in str(e) and "need n >= 1 and 0 <= k <= n" in str(e)


@pytest.mark.parametrize("confidence", [H, NH], ids=_id)
def test_wilson_interval_huge_confidence_named(confidence):
    e = refused(InputError, wilson_interval, 3, 10, confidence)
    assert e.field == "confidence"
    assert str(e).endswith("integer of 16610 bits>: must be in (0, 1)")


def test_wilson_interval_normal_messages_unchanged():
    assert str(refused(InputError, wilson_interval, 5, 3)) == (
        "k = 5, n = 3: need n >= 1 and 0 <= k <= n")
    assert str(refused(InputError, wilson_interval, 1, 3, 1.5)) == (
        "confidence = 1.5: must be in (0, 1)")
    lo, hi = wilson_interval(2**500, 2**500)          # the largest n accepted
    assert (lo, hi)[1] == 1.0


# ------------------------------------------------------------- campaign/execute.py
@pytest.mark.parametrize("workers", [execute.MAX_WORKERS + 1, 10**30, H], ids=_id)
def test_run_campaign_workers_above_limit(tmp_path, workers):
    e = refused(InputError, campaign().run, tmp_path / "out", workers=workers)
    assert e.field == "workers"
    assert "must be <= MAX_WORKERS = 1024" in str(e)
    assert not (tmp_path / "out").exists()             # nothing written, no cluster


def test_run_campaign_workers_huge_negative(tmp_path):
    e = refused(InputError, campaign().run, tmp_path / "out", workers=NH)
    assert e.field == "workers"
    assert str(e) == f"workers = <a negative integer of {HBITS} bits>: must be an integer >= 1"


def test_largest_worker_count_accepted():
    assert execute._validate_workers(execute.MAX_WORKERS, None) == execute.MAX_WORKERS == 1024


def test_cli_campaign_workers_above_limit(tmp_path, capsys):
    from momex_opt.cli import main
    f = tmp_path / "c.toml"
    f.write_text(f'[campaign]\nproblem = "{EQ45}"\nruns = 2\nseed = 1\norbits = 0.1\n'
                 f'j2 = false\n\n[controller]\nkind = "pd"\nkp_n2 = 6.0\n', encoding="utf-8")
    out = tmp_path / "out"
    assert main(["campaign", str(f), "--workers", str(10**30), "--out", str(out),
                 "--quiet"]) == 2
    assert "MAX_WORKERS = 1024" in capsys.readouterr().err
    assert not out.exists()


# ------------------------------------------------------------- certify/schema.py
@pytest.fixture(scope="module")
def cert_dict(pair):
    n = pair.n
    return certify(pair, 6.0 * n**2, 1.0 * n).to_dict()


@pytest.mark.parametrize("path", [("decay_rate",), ("modal", "n"), ("scaling", "t0"),
                                  ("problem", "nsats")], ids=_id)
def test_certificate_from_dict_with_a_5000_digit_int(cert_dict, path):
    import copy
    d = copy.deepcopy(cert_dict)
    o = d
    for p in path[:-1]:
        o = o[p]
    assert path[-1] in o
    o[path[-1]] = H
    e = refused(CertificateError, lambda: Certificate.from_dict(d).verify())
    assert f"<an integer of {HBITS} bits>" in str(e)
    assert ".".join(path) in str(e)


# ------------------------------------------------------------- certify/api.py, lmi.py
A2 = np.array([[0.0, 1.0], [-1.0, -1.0]])
B2 = np.array([[0.0], [1.0]])
K2 = np.zeros((1, 2))


@pytest.mark.parametrize("which", ["A", "B"], ids=_id)
@pytest.mark.parametrize("big", [B400, H, -B400], ids=_id)
def test_synthesize_gains_huge_model_named(which, big):
    A = A2.tolist()
    B = B2.tolist()
    (A if which == "A" else B)[1][0] = big
    e = refused(InputError, synthesize_gains, (A, B), 0.1, structure="full")
    assert e.field == which
    assert str(e).startswith(f"{which} = ") and "must be an array of real numbers" in str(e)


@pytest.mark.parametrize("big", [B400, H], ids=_id)
def test_synthesize_gains_huge_disturbance_named(pair, big):
    e = refused(InputError, synthesize_gains, pair, 0.1 * pair.n, structure="full",
                disturbance=[[big]] * 8)
    assert e.field == "disturbance"
    assert "must be an array of real numbers" in str(e)


def test_synthesize_gains_huge_control_weight_keeps_the_certificate(pair):
    """control_weight = 2**64 - 1 made python-control's LQR comparison raise LinAlgError;
    the comparison is a statistic: the synthesized, verified gain is returned."""
    cert = synthesize_gains(pair, 0.1 * pair.n, control_weight=U64MAX)
    assert cert.success
    assert "lqr" not in cert.stats and "LinAlgError" in cert.stats["lqr_failed"]


@pytest.mark.parametrize("kw, field, part", [
    (dict(rtol=B400), "rtol", "too large for a float"),
    (dict(rtol=-B400), "rtol", "too large for a float"),
    (dict(rtol=1.0), "rtol", "rtol = 1.0: must be < 1"),
    (dict(rtol=0.0), "rtol", "rtol = 0.0: must be > 0"),
    (dict(lo=B400), "lo", "too large for a float"),
    (dict(lo=-1.0), "lo", "lo = -1.0: must be >= 0"),
    (dict(hi=H), "hi", "too large for a float"),
    (dict(hi=math.nan), "hi", "hi = nan: must be finite"),
    (dict(lo=U64MAX), "hi", "need lo < hi"),
    (dict(hi="2 MAX_GAIN_ND n^2"), "hi", "the largest gain certify() takes"),
], ids=_id)
def test_min_certified_gain_bracket_and_rtol_checked(pair, kw, field, part):
    kc = 4.0 * pair.n**2
    args = dict(lo=0.5 * kc, hi=2.0 * kc, rtol=1e-3)
    args.update(kw)
    if args["hi"] == "2 MAX_GAIN_ND n^2":
        args["hi"] = 2.0 * MAX_GAIN_ND * pair.n**2
    e = refused(InputError, min_certified_gain, pair, pair.n, args["lo"], args["hi"],
                rtol=args["rtol"])
    assert e.field == field
    assert part in str(e)


def test_min_certified_gain_largest_hi_reaches_the_search(pair):
    """hi = MAX_GAIN_ND n^2 passes the checks; no certificate exists there, which is
    said (as before), not a LinAlgError."""
    kc = 4.0 * pair.n**2
    e = refused(InputError, min_certified_gain, pair, pair.n, 0.5 * kc,
                MAX_GAIN_ND * pair.n**2)
    assert e.field == "hi" and "not certified" in str(e)


def test_certify_huge_gain_lmi_is_not_a_linalg_error(pair):
    """kp = 2**64 - 1 (1.5e25 n^2, below MAX_GAIN_ND): the closed-form Lyapunov solve hit
    a zero pivot; now a solver failure, reported as NotCertifiable."""
    e = refused(NotCertifiable, certify, pair, float(U64MAX), 1e-3, method="lmi")
    assert "solver_error" in str(e)
    e = refused(InputError, min_certified_gain, pair, 1e-3, 0.5 * 4.0 * pair.n**2, U64MAX)
    assert e.field == "hi" and "not certified" in str(e)


@pytest.mark.parametrize("opts, part", [
    ({"max_iter": B400}, "<an integer of 1329 bits>: must be an integer in 0..2147483647"),
    ({"max_iter": H}, f"<an integer of {HBITS} bits>"),
    ({"max_iter": -B400}, "must be an integer in 0..2147483647"),
    ({"max_iters": U64MAX}, "np.uint64(18446744073709551615): must be an integer in 0.."),
    ({"max_iter": lmi.C_INT_MAX + 1}, "2147483648: must be an integer in 0..2147483647"),
    ({"max_iters": -1}, "-1: must be an integer in 0.."),
    ({"eps_abs": math.nan}, "solver_options['eps_abs'] = nan: must be finite"),
    ({"time_limit": math.inf}, "solver_options['time_limit'] = inf: must be finite"),
    ({1: 2}, "must be a dict of solver settings (str keys)"),
    ([("max_iter", 5)], "must be a dict of solver settings"),
], ids=_id)
@pytest.mark.parametrize("entry", ["certify_model", "certify", "synthesize_gains"], ids=_id)
def test_solver_options_checked_before_any_solve(pair, opts, part, entry):
    if entry == "certify_model":
        call = lambda: certify_model(A2, B2, K2, decay_rate=0.1, solver="CLARABEL",  # noqa
                                     solver_options=opts)
    elif entry == "certify":
        n = pair.n
        call = lambda: certify(pair, 6.0 * n**2, n, solver_options=opts)  # noqa: E731
    else:
        call = lambda: synthesize_gains(pair, 0.1 * pair.n, solver_options=opts)  # noqa
    e = refused(InputError, call)
    assert e.field == "solver_options"
    assert part in str(e)


def test_solver_options_largest_integer_accepted():
    assert lmi.check_solver_options({"max_iter": lmi.C_INT_MAX, "verbose": False,
                                     "eps": 1e-8}) == {"max_iter": 2**31 - 1,
                                                       "verbose": False, "eps": 1e-8}
    assert lmi.check_solver_options({"max_iters": np.int64(0)}) == {"max_iters": 0}
    assert lmi.check_solver_options(None) == {}
    # Clarabel stores max_iter in a u32: the C-int limit is solved with
    c = certify_model(A2, B2, K2, decay_rate=0.1, solver="CLARABEL",
                      solver_options={"max_iter": lmi.C_INT_MAX})
    assert c.success


@pytest.mark.parametrize("solver, opts", [("SCS", {"max_iters": 0}),
                                          ("CLARABEL", {"bogus": 1})], ids=_id)
def test_solver_refusing_an_option_names_solver_options(solver, opts):
    """An option the solver itself refuses (its own range or key rules) comes back as an
    InputError naming solver_options, not the solver's TypeError / ValueError."""
    e = refused(InputError, certify_model, A2, B2, K2, decay_rate=0.1, solver=solver,
                solver_options=opts)
    assert e.field == "solver_options"
    assert f"refused by {solver}" in str(e)


# ------------------------------------------------------------- section5.py
@pytest.fixture(scope="module")
def case45():
    return eq45_case()


@pytest.mark.parametrize("kw, field, part", [
    (dict(lo=B400), "lo", "lo = <an integer of 1329 bits>: too large for a float"),
    (dict(lo=-H), "lo", f"lo = <a negative integer of {HBITS} bits>: too large for a float"),
    (dict(hi=B400), "hi", "hi = <an integer of 1329 bits>: too large for a float"),
    (dict(hi=math.inf), "hi", "hi = inf: must be finite"),
    (dict(iterations=B400), "iterations",
     "iterations = <an integer of 1329 bits>: must be an integer in 0..100"),
    (dict(iterations=H), "iterations", f"<an integer of {HBITS} bits>"),
    (dict(iterations=MAX_ITERATIONS + 1), "iterations", "101: must be an integer in 0..100"),
    (dict(iterations=-1), "iterations", "must be an integer in 0..100"),
    (dict(iterations=3.0), "iterations", "must be an integer in 0..100"),
    (dict(ratio=B400), "ratio", "ratio = <an integer of 1329 bits>: too large for a float"),
    (dict(ratio=-H), "ratio", "too large for a float"),
    (dict(ratio=0.0), "ratio", "ratio = 0.0: must be > 0"),
], ids=_id)
def test_nonlinear_critical_gain_arguments_checked(case45, kw, field, part):
    eq, pert = case45
    args = dict(lo=3.9, hi=4.1)
    args.update(kw)
    lo, hi = args.pop("lo"), args.pop("hi")
    e = refused(InputError, nonlinear_critical_gain, eq, pert, lo, hi, j2=False,
                orbits=0.05, **args)
    assert e.field == field
    assert part in str(e)


def test_nonlinear_critical_gain_bracket_message_unchanged(case45):
    eq, pert = case45
    e = refused(InputError, nonlinear_critical_gain, eq, pert, 4.1, 3.9)
    assert e.field == "lo"
    assert str(e) == ("bracket (lo, hi) = (4.1, 3.9): must be finite with 0 <= lo < hi "
                      "(units of n^2)")


def test_nonlinear_critical_gain_largest_iterations_accepted(case45):
    """iterations = MAX_ITERATIONS is accepted; a bracket whose low end tests stable ends
    after that one 0.05-orbit trial."""
    eq, pert = case45
    res = nonlinear_critical_gain(eq, pert, 20.0, 30.0, j2=False, orbits=0.05,
                                  iterations=MAX_ITERATIONS, ratio=1e300)
    assert not res.found and len(res.trials) == 1


@pytest.mark.parametrize("fn", [inclination_study, j2_gain_study], ids=_id)
@pytest.mark.parametrize("incs, field, part", [
    ([45.0, B400], "inclinations_deg[1]", "= <an integer of 1329 bits>: too large for a float"),
    ([-H], "inclinations_deg[0]", "too large for a float"),
    ([math.nan], "inclinations_deg[0]", "inclinations_deg[0] = nan: must be finite"),
    ([0.0, 180.5], "inclinations_deg[1]", "180.5: must be in [-180, 180] (degrees)"),
    (45.0, "inclinations_deg", "must be a sequence of angles (degrees)"),
], ids=_id)
def test_studies_check_every_inclination_before_any_run(fn, incs, field, part):
    e = refused(InputError, fn, inclinations_deg=incs)
    assert e.field == field
    assert part in str(e)


def test_study_inclination_ends_accepted():
    assert section5._inclinations((-180, 180.0, np.float32(45))) == [-180.0, 180.0, 45.0]


@pytest.mark.parametrize("iterations", [B400, H, MAX_ITERATIONS + 1], ids=_id)
def test_j2_gain_study_iterations_checked_before_any_run(iterations):
    e = refused(InputError, j2_gain_study, iterations=iterations)
    assert e.field == "iterations" and "must be an integer in 0..100" in str(e)


# ------------------------------------------------------------- mpc/comparison.py
@pytest.mark.parametrize("orbits, shown", [(B400, "<an integer of 1329 bits>"),
                                           (NH, f"<a negative integer of {HBITS} bits>"),
                                           (True, "True")], ids=_id)
def test_compare_mpc_pd_huge_orbits_named(case45, orbits, shown):
    eq, p = case45
    e = refused(InputError, compare_mpc_pd, {"eq45": (eq, p, (4.01,))}, orbits=orbits)
    assert e.field == "orbits"
    assert str(e) == f"orbits = {shown}: must be a finite number > 0"


@pytest.mark.parametrize("gains, field, part", [
    ((4.01, B400), "cases['b'][2][1]", "<an integer of 1329 bits>: too large for a float"),
    ((H,), "cases['b'][2][0]", "too large for a float"),
    ((-1.0,), "cases['b'][2][0]", "cases['b'][2][0] = -1.0: must be >= 0"),
    (4.01, "cases['b'][2]", "cases['b'][2] = 4.01: must be a sequence of PD gains"),
], ids=_id)
def test_compare_mpc_pd_gains_of_every_case_checked_before_any_run(case45, gains, field,
                                                                  part):
    eq, p = case45
    cases = {"a": (eq, p, (4.01,)), "b": (eq, p, gains)}     # "a" is not flown
    e = refused(InputError, compare_mpc_pd, cases, orbits=0.05)
    assert e.field == field
    assert part in str(e)


@pytest.mark.parametrize("deadband, part", [(B400, "too large for a float"),
                                            (-H, "too large for a float"),
                                            (0.0, "deadband = 0.0: must be > 0")], ids=_id)
def test_compare_mpc_pd_deadband_checked(case45, deadband, part):
    eq, p = case45
    e = refused(InputError, compare_mpc_pd, {"eq45": (eq, p, (4.01,))}, orbits=0.05,
                deadband=deadband)
    assert e.field == "deadband"
    assert part in str(e)


def test_compare_mpc_pd_case_gains_accepted(case45):
    eq, p = case45
    assert _case("x", (eq, p, [0.0, np.float64(1e300), 4]))[2] == (0.0, 1e300, 4.0)


# ------------------------------------------------------------- sim/frames.py
@pytest.mark.parametrize("mu, part", [(-1.0, "mu = -1.0: must be > 0"),
                                      (0, "mu = 0.0: must be > 0"),
                                      (math.nan, "mu = nan: must be finite"),
                                      (B400, "mu = <an integer of 1329 bits>: too large"),
                                      (NH, f"mu = <a negative integer of {HBITS} bits>: too large")],
                         ids=_id)
def test_reference_initial_state_mu_checked(mu, part):
    e = refused(InputError, reference_initial_state, 6800e3, 0.5, mu=mu)
    assert e.field == "mu"
    assert part in str(e)


def test_frames_mu_checked_and_smallest_accepted():
    e = refused(InputError, hill_to_eci, np.zeros((1, 6)), reference_initial_state(6800e3, 0.5),
                mu=0.0)
    assert e.field == "mu"
    tiny = reference_initial_state(6800e3, 0.5, start="circular", mu=5e-324)
    assert np.all(np.isfinite(tiny)) and tiny[0] == 6800e3
    from momex_opt.constants import MU_EARTH
    np.testing.assert_array_equal(reference_initial_state(6800e3, 0.5),
                                  reference_initial_state(6800e3, 0.5, mu=MU_EARTH))


def test_a_solver_panic_is_a_failed_solve_not_an_escape():
    # Clarabel (Rust) panics on tolerances of 1e-30 ("Eigval error"): pyo3 raises a
    # PanicException, a BaseException that went through every except clause; it is the
    # solver failing on valid options, so the certificate is refused as such
    o = Orbit(radius=6800e3)
    eq = chain_equilibrium([1000.0, 100.0], [110.0], o)
    with pytest.raises(NotCertifiable) as e:
        certify(eq, 8 * o.n**2, kd=2 * o.n, method="lmi", solver="CLARABEL",
                   solver_options={"tol_gap_abs": 1e-30, "tol_gap_rel": 1e-30,
                                   "tol_feas": 1e-30})
    assert "solver_error" in str(e.value)


@pytest.mark.parametrize("kw", [
    dict(controller={"kind": "mpc", "dt": 3000.0, "horizon": 5}),
    dict(controller={"kind": "mpc", "horizon": 5}, sweep={"dt": [60.0, 3000.0]}),
], ids=["controller", "sweep"])
def test_campaign_mpc_dt_beyond_half_the_period_is_refused_at_load(kw):
    # the controller table's rule (problems.load_controller), for every grid point:
    # each run would otherwise be refused by MPCController and stored as a failed row
    with pytest.raises(InputError) as e:
        Campaign(problem=EQ45, runs=1, seed=1, orbits=0.01, **kw)
    assert e.value.field == "dt"
    assert "3000 s is longer than half the orbital period, 2790.25795 s" in str(e.value)


def test_campaign_noise_period_within_the_simulators_steps():
    disp = {"thrust_noise_rel": 0.1, "noise_period": 1e-300}
    with pytest.raises(InputError) as e:
        Campaign(problem=EQ45, runs=1, seed=1, orbits=0.01, dispersions=disp,
                 controller={"kind": "pd", "kp_n2": 4.0})
    assert e.value.field == "noise_period"
    T = 0.01 * Orbit(radius=6800e3).period
    assert (f"noise_period = 1e-300 s: {T / 1e-300:.3g} noise periods over the {T:.6g} s run, "
            f"more than the simulator's MAX_STEPS = 1e+07") in str(e.value)
    disp["noise_period"] = 10.0
    Campaign(problem=EQ45, runs=1, seed=1, orbits=0.01, dispersions=disp,
             controller={"kind": "pd", "kp_n2": 4.0})
