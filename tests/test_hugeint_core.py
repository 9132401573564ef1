"""Huge numbers get the package's own errors (red team, 2026-12-17).

Python cannot print an int of more than 4300 digits (``ValueError: Exceeds the limit``)
and ``float(10**400)`` overflows; both used to escape from the checks that were about to
refuse such a value, in place of the InputError naming the field. TOML integers are
64-bit (TOML 1.0); Python's tomllib reads any size, so problem files keep the range.
Integers too long to print are shown as "<an integer of N bits>"."""

import re

import numpy as np
import pytest

import momex_opt as mx
from momex_opt._validate import shown
from momex_opt.exceptions import InputError, ProblemFileError
from momex_opt.mpc import MPCController
from momex_opt.mpc.solvers import check_solver_options
from momex_opt.problems import load_problem
from momex_opt.sim.controllers import ReconfigurationController

ORBIT = mx.Orbit(radius=6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
BIG = 10**5000                      # 16610 bits, 5001 digits
EQ45 = open("problems/eq45_two_craft.toml", encoding="utf-8").read()


def test_shown_keeps_normal_values_and_names_the_size_of_huge_ones():
    for v in (5, -7, np.int64(3), 2**200 - 1, 1.5, 1e300, -1e300, np.float64(1e300), "x",
              True, None, [1, 2], (3,)):
        assert shown(v) is v
    assert f"{shown(BIG)}" == "<an integer of 16610 bits>"
    assert f"{shown(-BIG)!r}" == "<a negative integer of 16610 bits>"
    assert f"{shown(2**200):g}" == "<an integer of 201 bits>"     # a float format too
    assert repr(shown(np.uint64(2**64 - 1))) == "np.uint64(18446744073709551615)"


@pytest.mark.parametrize("call, field, message", [
    (lambda: mx.center_of_mass_position([1.0, 2.0], [1.0, 2.0], BIG), "index",
     "index = <an integer of 16610 bits>: must be in 0..1"),
    (lambda: mx.center_of_mass_position([1.0, 2.0], [1.0, 2.0], -BIG), "index",
     "index = <a negative integer of 16610 bits>: must be in 0..1"),
    (lambda: mx.center_of_mass_position([1.0, 2.0], [1.0, 2.0], 1.5), "index",
     "index = 1.5: must be an integer"),
    (lambda: mx.center_of_mass_position([1.0, 2.0], [10**400, 2.0], 1), "z",
     "must be real numbers within the float range"),
    (lambda: mx.linear.coupling_eigenvalues(PAIR, BIG), "select",
     "select = <an integer of 16610 bits>: must be 'all' or 'max'"),
    (lambda: mx.paper_gain_bound(-BIG, 1e-3), "N",
     "N = <a negative integer of 16610 bits>: must be an integer >= 2"),
    (lambda: mx.ReconfigurationProblem(PAIR, PAIR, 100.0, intervals=BIG), "intervals",
     "intervals = <an integer of 16610 bits>: must be between 1 and 20000"),
    (lambda: ReconfigurationController(20.0, 1.0, link=-BIG), "link",
     "link = <a negative integer of 16610 bits>: must be a link index >= 0"),
    (lambda: ReconfigurationController(20.0, 1.0, link=True), "link",
     "link = True: must be a link index >= 0"),
    (lambda: mx.simulate(PAIR, orbits=0.01,
                         controller=ReconfigurationController(20.0, 1e-3, link=BIG)), "link",
     "link = <an integer of 16610 bits>: the formation has 1 link(s)"),
    (lambda: MPCController(PAIR, 60.0, horizon=BIG), "horizon",
     "horizon = <an integer of 16610 bits>: must be in 1..10000"),
    (lambda: MPCController(PAIR, 60.0, horizon=-BIG), "horizon",
     "horizon = <a negative integer of 16610 bits>: must be in 1..10000"),
    (lambda: check_solver_options({"eps_abs": 10**400}), "solver_options",
     "solver_options['eps_abs'] = <an integer of 1329 bits>: must be a finite number"),
    (lambda: check_solver_options({"rho": -BIG}, "casadi"), "solver_options",
     "solver_options['rho'] = <a negative integer of 16610 bits>: must be a finite number"),
    (lambda: check_solver_options({"max_iter": BIG}), "solver_options",
     "solver_options['max_iter'] = <an integer of 16610 bits>: must be an integer, in 1..1000000"),
    (lambda: check_solver_options({"polish_refine_iter": BIG}), "solver_options",
     "solver_options['polish_refine_iter'] = <an integer of 16610 bits>: must be at most "
     "2147483647"),
    (lambda: check_solver_options({"scaling": -BIG}), "solver_options",
     "solver_options['scaling'] = <a negative integer of 16610 bits>: must be an integer"),
    (lambda: mx.solve_equilibrium([100.0, 100.0], [[0, 0, 10.0], [0, 0, -1e308]], [(0, 1)],
                                  ORBIT), "positions",
     "positions[1] is inf m from the reference: beyond 0.05 x the orbit radius"),
], ids=["com-index", "com-index-neg", "com-index-float", "com-z", "select", "N", "intervals",
        "link-neg", "link-bool", "link-setup", "horizon", "horizon-neg", "osqp-float",
        "casadi-float", "osqp-int", "osqp-c-int", "osqp-int-neg", "positions"])
def test_huge_values_are_refused_by_name(call, field, message):
    with pytest.raises(InputError) as e:
        call()
    assert e.value.field == field
    assert message in str(e.value)


def test_the_accepted_side_of_the_new_rules():
    assert mx.center_of_mass_position([1.0, 2.0], [np.nan, 2.0], np.int64(0))[0] == -4.0
    assert ReconfigurationController(20.0, 1.0, link=np.int64(0)).link == 0
    assert check_solver_options({"eps_abs": np.float32(0.5), "max_iter": 10**6,
                                 "polish_refine_iter": 2**31 - 1}) == {
        "eps_abs": 0.5, "max_iter": 10**6, "polish_refine_iter": 2**31 - 1}
    # the Hill model's extent, 0.05 x the orbit radius, is the rule (checked before the
    # search for coincident satellites, which overflowed at 1e308 m)
    eq = mx.solve_equilibrium([100.0, 100.0], [[0, 0, 3.3e5], [0, 0, -3.3e5]], [(0, 1)],
                              ORBIT)
    assert eq.alpha[0] > 0


def _file(tmp_path, text):
    p = tmp_path / "p.toml"
    p.write_text(text, encoding="utf-8")
    return p


@pytest.mark.parametrize("value, message", [
    (str(2**63), "orbit.radius: 9223372036854775808 is outside the 64-bit integer range"),
    (str(-2**63 - 1), "outside the 64-bit integer range"),
    (str(2**1100), "orbit.radius: <an integer of 1101 bits> is outside the 64-bit"),
], ids=["2**63", "-2**63-1", "2**1100"])
def test_toml_integers_beyond_64_bits_are_refused_by_field(tmp_path, value, message):
    text = re.sub(r"(?m)^radius = 6800e3.*$", f"radius = {value}", EQ45)
    with pytest.raises(ProblemFileError) as e:
        load_problem(_file(tmp_path, text))
    assert e.value.field == "orbit.radius" and message in str(e.value)


def test_toml_integer_at_the_64_bit_edge_reaches_the_physical_rule(tmp_path):
    text = re.sub(r"(?m)^radius = 6800e3.*$", f"radius = {2**63 - 1}", EQ45)
    with pytest.raises(ProblemFileError) as e:
        load_problem(_file(tmp_path, text))
    assert e.value.field == "orbit.radius" and "mean motion" in str(e.value)


def test_toml_integer_longer_than_python_reads_is_a_problem_file_error(tmp_path):
    text = re.sub(r"(?m)^radius = 6800e3.*$", "radius = 1" + "0" * 5000, EQ45)
    with pytest.raises(ProblemFileError) as e:
        load_problem(_file(tmp_path, text))
    assert e.value.field == "path"
    assert "not valid TOML: Exceeds the limit (4300 digits)" in str(e.value)
    assert "set_int_max_str_digits" not in str(e.value)


@pytest.mark.parametrize("line, field, message", [
    ("kp_n2 = [1e308]", "control.kp_n2", ": 1e+308 n^2: its size must be at most 1e+100 n^2"),
    ("kp_n2 = [4.0, -1e101]", "control.kp_n2", ": -1e+101 n^2: its size must be at most"),
    ("kp = [1e300]", "control.kp", "e+305 n^2: its size must be at most 1e+100 n^2"),
    ("kd = 1e308", "control.kd", ": inf n: its size must be at most 1e+100 n"),
], ids=["kp_n2", "kp_n2-neg", "kp", "kd"])
def test_control_gains_beyond_the_certificates_bound_are_refused(tmp_path, line, field,
                                                                  message):
    key = line.split(" = ")[0]
    text = EQ45.replace("kp_n2 = [4.01, 3.99, 8.0]", "" if key != "kp_n2" else line)
    if key != "kp_n2":
        text = text.replace("kd = 0.0", line if key == "kd" else "kd = 0.0\n" + line)
    with pytest.raises(ProblemFileError) as e:
        load_problem(_file(tmp_path, text))
    assert e.value.field == field and message in str(e.value)
    assert str(e.value).startswith(f"{tmp_path / 'p.toml'}: {field}: ")


def test_control_gain_at_the_bound_is_accepted(tmp_path):
    text = EQ45.replace("kp_n2 = [4.01, 3.99, 8.0]", "kp_n2 = [1e100]")
    p = load_problem(_file(tmp_path, text))
    assert p.kp[0] / ORBIT.n**2 == pytest.approx(1e100, rel=1e-12)


def test_control_gain_bound_is_read_as_given_whatever_the_radius(tmp_path):
    # kp_n2 = 1e100 was refused at 0.6 % of radii: 1e100 n^2 / n^2 rounded past 1e100
    for radius in (7585e3, 6625156.289072268, 6800e3):
        text = re.sub(r"(?m)^radius = 6800e3.*$", f"radius = {radius!r}", EQ45).replace(
            "kp_n2 = [4.01, 3.99, 8.0]", "kp_n2 = [1e100]")
        assert load_problem(_file(tmp_path, text)).kp[0] > 0


@pytest.mark.parametrize("table, field, message", [
    ('kind = "pd"\nkp_n2 = 1e101', "controller.kp_n2", "1e+101 n^2: its size must be at most"),
    ('kind = "pd"\nkp = 1e300', "controller.kp", "n^2: its size must be at most 1e+100 n^2"),
    ('kind = "pd"\nkp_n2 = 4.0\nkd_n = 1e101', "controller.kd_n", "1e+101 n: its size"),
    ('kind = "mpc"\ndt = 3000.0', "controller.dt",
     "3000 s is longer than half the orbital period, 2790.25795 s"),
])
def test_controller_table_bounds(tmp_path, table, field, message):
    text = re.sub(r'(?ms)^\[controller\].*?(?=^\[|\Z)', f"[controller]\n{table}\n", EQ45)
    with pytest.raises(ProblemFileError) as e:
        load_problem(_file(tmp_path, text))
    assert e.value.field == field and message in str(e.value)
    assert str(e.value).startswith(f"{tmp_path / 'p.toml'}: {field}: ")


def test_controller_si_gain_just_past_the_bound(tmp_path):
    n = ORBIT.n
    for kp, refused in ((1.01e100 * n**2, True), (0.99e100 * n**2, False)):
        text = re.sub(r'(?ms)^\[controller\].*?(?=^\[|\Z)',
                      f'[controller]\nkind = "pd"\nkp = {kp!r}\n', EQ45)
        if refused:
            with pytest.raises(ProblemFileError) as e:
                load_problem(_file(tmp_path, text))
            assert e.value.field == "controller.kp" and "1.01e+100 n^2" in str(e.value)
        else:
            load_problem(_file(tmp_path, text))


def test_numpy_numbers_in_python_tables_and_options():
    from momex_opt.campaign import Campaign
    from momex_opt.ocp.scp import ScpOptions
    c = Campaign(problem="problems/eq45_two_craft.toml", runs=1, seed=1, orbits=0.01,
                 controller={"kind": "pd", "kp_n2": np.float32(4.0)})
    assert c.runs == 1
    c = Campaign(problem="problems/eq45_two_craft.toml", runs=1, seed=1, orbits=0.01,
                 controller={"kind": "mpc", "horizon": np.int64(5)})
    assert c.runs == 1
    assert ScpOptions.from_dict({"second_order": np.bool_(False)}).second_order is False
    with pytest.raises(InputError) as e:                 # not a TOML file: no TOML blamed
        Campaign(problem="problems/eq45_two_craft.toml", runs=1, seed=1, orbits=0.01,
                 controller={"kind": "pd", "kp": 10**400})
    assert "outside the 64-bit integer range" in str(e.value)


def test_options_must_be_a_dict_with_str_keys():
    for bad in ([1], {1: 2}, "eps_abs"):
        with pytest.raises(InputError) as e:
            check_solver_options(bad)
        assert e.value.field == "solver_options"
        assert str(e.value) == f"solver_options = {bad!r}: must be a dict of OSQP settings"


def test_unprintable_values_are_shown_by_type():
    from fractions import Fraction
    from momex_opt.ocp.scp import ScpOptions
    huge = Fraction(BIG, 3)                  # its repr raises past 4300 digits
    assert repr(shown(huge)) == "<a Fraction that cannot be printed>"
    with pytest.raises(InputError) as e:
        ScpOptions.from_dict({"tol": huge})
    assert str(e.value) == ("solver_options['tol'] = <a Fraction that cannot be printed>: "
                            "must be a finite number > 0")
    for call, field in ((lambda: MPCController(PAIR, 60.0, cost=BIG), "cost"),
                        (lambda: mx.simulate(PAIR, orbits=0.1, method=BIG), "method"),
                        (lambda: mx.simulate(BIG, orbits=0.1), "equilibrium"),
                        (lambda: mx.chain_equilibrium([1.0, 1.0], [110.0], BIG), "orbit"),
                        (lambda: ScpOptions.from_dict(BIG), "solver_options")):
        with pytest.raises(InputError) as e:
            call()
        assert e.value.field == field and "<an integer of 16610 bits>" in str(e.value)
