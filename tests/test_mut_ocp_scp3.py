"""``ScpOptions.from_dict``: every refusal by field and message, on both sides of each
rule, and the defaults the docstring states (issue 13, ninth pass: the options are
the first thing a user's ``solver_options`` meet, and a loosened rule would let a
meaningless setting reach the iteration)."""

import math
import sys

import numpy as np
import pytest

from momex_opt.exceptions import InputError, SolverNotAvailable
from momex_opt.ocp.scp import ScpOptions

#: the docstring of ScpOptions and docs/reconfiguration.md: default values, typed here
DEFAULTS = {"max_iter": 100, "tol": 1e-6, "feas_tol": 1e-8, "penalty": 1e2,
            "penalty_max": 1e9, "trust_radius": 1.0, "trust_min": 1e-10,
            "subsolver": "highs-simplex", "substeps": None, "second_order": True}


def _refused(opts):
    with pytest.raises(InputError) as e:
        ScpOptions.from_dict(opts)
    assert e.value.field == "solver_options"
    return str(e.value)


@pytest.mark.parametrize("opts", [None, {}])
def test_defaults(opts):
    got = ScpOptions.from_dict(opts)
    assert {k: getattr(got, k) for k in DEFAULTS} == DEFAULTS
    assert type(got.max_iter) is int and type(got.second_order) is bool


def test_every_field_is_taken_as_given():
    given = {"max_iter": 7, "tol": 2e-5, "feas_tol": 3e-9, "penalty": 5.0, "penalty_max": 50.0,
             "trust_radius": 0.5, "trust_min": 1e-3, "subsolver": "clarabel", "substeps": 4,
             "second_order": False}
    got = ScpOptions.from_dict(given)
    assert {k: getattr(got, k) for k in given} == given


@pytest.mark.parametrize("opts", [[("tol", 1e-3)], "tol=1e-3", 3, ScpOptions()])
def test_not_a_mapping(opts):
    assert _refused(opts) == (f"solver_options = {opts!r}: must be a dict of ScpOptions "
                              f"fields or None")


def test_a_mapping_that_is_not_a_dict_is_read():
    from types import MappingProxyType
    assert ScpOptions.from_dict(MappingProxyType({"max_iter": 3})).max_iter == 3


def test_unknown_keys_are_listed_sorted_with_the_known_ones():
    known = sorted(DEFAULTS)
    assert _refused({"zeta": 1, "alpha": 2, "tol": 1e-3}) == (
        f"solver_options has unknown key(s) ['alpha', 'zeta']: known are {known}")


@pytest.mark.parametrize("sub", ["HiGHS", "ipopt", "", None, "highs "])
def test_subsolver_must_be_one_of_three(sub):
    assert _refused({"subsolver": sub}) == (
        f"solver_options['subsolver'] = {sub!r}: must be one of "
        f"('highs-simplex', 'highs', 'clarabel')")


@pytest.mark.parametrize("sub", ["highs-simplex", "highs", "clarabel"])
def test_each_subsolver_is_accepted(sub):
    assert ScpOptions.from_dict({"subsolver": sub}).subsolver == sub


def test_highs_simplex_without_highspy(monkeypatch):
    monkeypatch.setitem(sys.modules, "highspy", None)      # import highspy -> ImportError
    with pytest.raises(SolverNotAvailable) as e:
        ScpOptions.from_dict({"subsolver": "highs-simplex"})
    assert str(e.value) == ("solver_options['subsolver'] = 'highs-simplex' needs the highspy "
                            "package (pip install highspy)")
    assert e.value.field == "solver_options"
    with pytest.raises(SolverNotAvailable):
        ScpOptions.from_dict(None)                            # the default needs it too
    assert ScpOptions.from_dict({"subsolver": "highs"}).subsolver == "highs"


@pytest.mark.parametrize("v", [1, 0, None, "yes", 1.0])
def test_second_order_must_be_a_bool(v):
    assert _refused({"second_order": v}) == (
        f"solver_options['second_order'] = {v!r}: must be True or False")


@pytest.mark.parametrize("v", [0, -1, True, False, 2.0, "3", None])
def test_max_iter_must_be_an_integer_at_least_one(v):
    assert _refused({"max_iter": v}) == (
        f"solver_options['max_iter'] = {v!r}: must be an integer >= 1")


def test_max_iter_one_is_accepted():
    assert ScpOptions.from_dict({"max_iter": 1}).max_iter == 1


@pytest.mark.parametrize("name, v", [("max_iter", np.int64(3)), ("max_iter", np.int32(1)),
                                     ("substeps", np.int64(7)), ("substeps", np.uint16(200)),
                                     ("max_iter", np.uint64(1_000_000))])
def test_numpy_integers_are_integers_stored_as_int(name, v):
    # as for ``intervals``: a count read from an array is accepted, and stored as int
    got = getattr(ScpOptions.from_dict({name: v}), name)
    assert got == int(v) and type(got) is int


@pytest.mark.parametrize("name, v, rule", [
    ("max_iter", np.int64(0), "must be an integer >= 1"),
    ("max_iter", np.uint64(2**64 - 1), "must be at most 1000000"),
    ("max_iter", np.bool_(True), "must be an integer >= 1"),
    ("max_iter", np.float64(3.0), "must be an integer >= 1"),
    ("substeps", np.int64(201), "must be None or an integer in [1, 200]"),
    ("substeps", np.bool_(True), "must be None or an integer in [1, 200]"),
    ("substeps", np.timedelta64(5, "s"), "must be None or an integer in [1, 200]"),
    ("max_iter", np.timedelta64(5, "s"), "must be an integer >= 1"),
    ("max_iter", np.timedelta64("NaT"), "must be an integer >= 1")])
def test_numpy_non_counts_are_refused(name, v, rule):
    assert _refused({name: v}) == f"solver_options['{name}'] = {v!r}: {rule}"


@pytest.mark.parametrize("name, v, shown, rule", [
    ("max_iter", 10**5000, "<an integer of 16610 bits>", "must be at most 1000000"),
    ("max_iter", 1_000_001, "1000001", "must be at most 1000000"),
    ("max_iter", -10**5000, "<a negative integer of 16610 bits>", "must be an integer >= 1"),
    ("tol", 10**400, "<an integer of 1329 bits>", "must be a finite number > 0"),
    ("feas_tol", -10**5000, "<a negative integer of 16610 bits>",
     "must be a finite number > 0"),
    ("substeps", 10**5000, "<an integer of 16610 bits>",
     "must be None or an integer in [1, 200]")],
    ids=["max_iter-huge", "max_iter-limit", "max_iter-negative", "tol-1e400", "feas_tol-negative",
         "substeps-huge"])
def test_integers_too_large_to_print_or_convert_are_refused_by_name(name, v, shown, rule):
    # Python cannot print an int of more than 4300 digits (ValueError) and float() of
    # 10**400 overflows: the refusal must still be the InputError naming the option
    assert _refused({name: v}) == f"solver_options['{name}'] = {shown}: {rule}"


def test_max_iter_limit_and_numpy_floats():
    assert ScpOptions.from_dict({"max_iter": 1_000_000}).max_iter == 1_000_000
    got = ScpOptions.from_dict({"tol": np.float32(0.5), "penalty": np.int64(200)})
    assert (got.tol, got.penalty) == (0.5, 200.0) and type(got.penalty) is float


@pytest.mark.parametrize("name", ["tol", "feas_tol", "penalty", "penalty_max", "trust_radius",
                                  "trust_min"])
@pytest.mark.parametrize("v", [0, 0.0, -1e-300, math.nan, math.inf, -math.inf, True, False,
                               "1", None, 1j])
def test_positive_finite_numbers(name, v):
    opts = {name: v}
    if name == "penalty":
        opts["penalty_max"] = 1e300                 # so that only the value is wrong
    if name == "trust_min":
        opts["trust_radius"] = 1e300
    if name == "trust_radius":
        opts["trust_min"] = 1e-300
    assert _refused(opts) == f"solver_options['{name}'] = {v!r}: must be a finite number > 0"


@pytest.mark.parametrize("name", ["tol", "feas_tol", "penalty", "penalty_max", "trust_radius",
                                  "trust_min"])
@pytest.mark.parametrize("v", [5e-324, 1, 1e300])
def test_positive_finite_numbers_accepted(name, v):
    opts = {name: v}
    # the two order rules, kept true around the value under test
    if name == "penalty":
        opts["penalty_max"] = 1e300
    if name == "penalty_max":
        opts["penalty"] = 5e-324
    if name == "trust_radius":
        opts["trust_min"] = 5e-324 if v > 5e-324 else None
    if name == "trust_min":
        opts["trust_radius"] = 1.5e300
    if opts.get("trust_min", 0) is None:          # nothing is below the least subnormal
        assert _refused(opts).startswith("solver_options['trust_min'] = None")
        return
    if name == "tol" and v >= 1:                   # a relative decrease: below 1
        assert _refused(opts) == (f"solver_options['tol'] = {float(v)!r}: must be below 1 (a "
                                  f"relative objective decrease of 1 or more accepts every "
                                  f"feasible point as optimal)")
        return
    assert getattr(ScpOptions.from_dict(opts), name) == v


def test_tol_just_below_one_is_accepted():
    assert ScpOptions.from_dict({"tol": 0.9999999999999999}).tol == 0.9999999999999999


def test_penalty_max_at_least_penalty():
    assert ScpOptions.from_dict({"penalty": 10.0, "penalty_max": 10.0}).penalty_max == 10.0
    assert _refused({"penalty": 10.0, "penalty_max": 9.999999}) == (
        "solver_options['penalty_max'] = 9.999999 is below penalty = 10.0: must be >= penalty")
    assert _refused({"penalty_max": 99.0}) == (      # against the default penalty 100
        "solver_options['penalty_max'] = 99.0 is below penalty = 100.0: must be >= penalty")


def test_trust_min_below_trust_radius():
    assert ScpOptions.from_dict({"trust_min": 0.999999}).trust_min == 0.999999
    assert _refused({"trust_min": 1.0}) == (
        "solver_options['trust_min'] = 1.0: must be below trust_radius = 1.0")
    assert _refused({"trust_radius": 1e-10}) == (          # against the default trust_min
        "solver_options['trust_min'] = 1e-10: must be below trust_radius = 1e-10")


@pytest.mark.parametrize("v", [0, 201, 1000, -1, True, 2.0, "4"])
def test_substeps_none_or_an_integer_in_1_to_200(v):
    # at most MAX_SUBSTEPS (200), the transcription's own limit: 201..1000 were accepted
    # here and then refused by check_substeps as if the intervals needed them
    assert _refused({"substeps": v}) == (
        f"solver_options['substeps'] = {v!r}: must be None or an integer in [1, 200]")


@pytest.mark.parametrize("v", [None, 1, 200])
def test_substeps_accepted(v):
    assert ScpOptions.from_dict({"substeps": v}).substeps == v


def test_the_first_broken_rule_is_the_one_named():
    # the checks run in the documented order: keys, subsolver, second_order, max_iter,
    # the positive numbers (in field order), penalty_max, trust_min, substeps
    assert _refused({"subsolver": "x", "max_iter": 0}).startswith(
        "solver_options['subsolver']")
    assert _refused({"second_order": 0, "max_iter": 0}).startswith(
        "solver_options['second_order']")
    assert _refused({"max_iter": 0, "tol": 0}).startswith("solver_options['max_iter']")
    assert _refused({"tol": 0, "feas_tol": 0}).startswith("solver_options['tol']")
    assert _refused({"feas_tol": 0, "penalty": 0}).startswith("solver_options['feas_tol']")
    assert _refused({"penalty": 0, "penalty_max": 0}).startswith("solver_options['penalty']")
    assert _refused({"penalty_max": 0, "trust_radius": 0}).startswith(
        "solver_options['penalty_max'] = 0: must be a finite")
    assert _refused({"trust_radius": 0, "trust_min": 0}).startswith(
        "solver_options['trust_radius']")
    assert _refused({"penalty_max": 1.0, "trust_min": 5.0}).startswith(
        "solver_options['penalty_max'] = 1.0 is below")
    assert _refused({"trust_min": 5.0, "substeps": 0}).startswith("solver_options['trust_min']")
