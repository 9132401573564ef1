"""Problem files: every shipped file loads; bad files fail naming the field."""

from pathlib import Path

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.problems import load_problem

from conftest import mean_motion

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = sorted((ROOT / "problems").glob("*.toml"))


@pytest.mark.parametrize("path", PROBLEMS, ids=lambda p: p.stem)
def test_shipped_problem_loads_and_is_an_equilibrium(path):
    p = load_problem(path)
    assert p.source.startswith("Sec."), "each problem cites where in the paper it comes from"
    eq = p.equilibrium
    # Eq. (3) holds to round-off relative to the gravity-gradient force scale
    assert np.abs(eq.residual()).max() <= 1e-12 * eq.force_scale
    assert (eq.alpha > 0).all()


def test_eq45_problem_matches_paper():
    p = load_problem(ROOT / "problems" / "eq45_two_craft.toml")
    n2 = p.orbit.n**2
    # Eq. (45): z1 = 10 m, z2 = -100 m, y = 10 m; Eq. (10): alpha = m1 n^2 z1 = 0.013 N
    np.testing.assert_allclose(p.equilibrium.positions[:, 2], [10.0, -100.0], rtol=1e-12)
    assert round(p.equilibrium.alpha[0], 3) == 0.013
    # kp_n2 converted once at the boundary: 4.01 n^2
    assert p.kp[0] == pytest.approx(4.01 * n2, rel=1e-14)
    # Eq. (46) perturbation
    np.testing.assert_array_equal(p.perturbation[:, :3], [[0, 0.01, 0.01], [0.01, 0, 0]])


def test_fig3_problem_is_five_chains_of_five_at_50_m():
    p = load_problem(ROOT / "problems" / "fig3_five_chains.toml")
    eq = p.equilibrium
    chains = eq.chains()
    assert [c.size for c in chains] == [5] * 5
    for c in chains:
        np.testing.assert_allclose(-np.diff(eq.positions[c, 2]), 50.0, rtol=1e-12)
    # Sec. II.D: satellites nearer the y axis carry more exchange force (inner links of
    # a chain of 5 equal masses: alpha = n^2 m (2d, 3d) vs outer (2d)).
    a = eq.alpha[:4]
    assert a[1] > a[0] and a[2] > a[3]


def _write(tmp_path, text):
    f = tmp_path / "case.toml"
    f.write_text(text)
    return f


GOOD = """
source = "Sec. V, Eq. (45)"
[orbit]
radius = 6800e3
[formation]
kind = "chain"
masses = [1000.0, 100.0]
z = [10.0, -100.0]
"""


def test_si_gains_are_kept_and_agree_with_kp_n2(tmp_path):
    # Units (module docstring): kp in 1/s^2 is taken as given; kp_n2 is in units of n^2.
    # The reference n is Kepler's third law for r = 6800 km with WGS-84 mu, typed here.
    n = mean_motion(6800e3)
    kp_n2 = [4.01, 3.99, 8.0]
    si = [k * n**2 for k in kp_n2]                      # ~1e-6 1/s^2
    p_si = load_problem(_write(tmp_path, GOOD + f"[control]\nkp = {si!r}\nkd = 2.5e-4\n"))
    assert p_si.kp == pytest.approx(si, rel=1e-15)      # not multiplied by n^2 again
    assert p_si.kd == 2.5e-4
    (tmp_path / "n2").mkdir()
    p_n2 = load_problem(_write(tmp_path / "n2", GOOD + f"[control]\nkp_n2 = {kp_n2!r}\n"))
    # the same gains either way, to the round-off of n (rel ~1e-15)
    np.testing.assert_allclose(p_n2.kp, p_si.kp, rtol=1e-13)
    np.testing.assert_allclose(np.array(p_si.kp) / p_si.orbit.n**2, kp_n2, rtol=1e-13)


@pytest.mark.parametrize("text, field", [
    (GOOD + "colour = 3\n", "colour"),
    (GOOD.replace("radius = 6800e3", "radius = 6800e3\nheight = 1.0"), r"orbit\.height"),
    (GOOD.replace('source = "Sec. V, Eq. (45)"', ""), "source"),
    (GOOD.replace('masses = [1000.0, 100.0]', ""), r"formation\.masses"),
    (GOOD.replace('kind = "chain"', 'kind = "ring"'), r"formation\.kind"),
    (GOOD.replace('masses = [1000.0, 100.0]', 'masses = [1000.0, "a"]'), r"formation\.masses"),
    (GOOD.replace('masses = [1000.0, 100.0]', 'masses = [1000.0, -1.0]'), r"formation\.masses"),
    (GOOD.replace('z = [10.0, -100.0]', 'z = [10.0, -10.0]'), r"formation\.z"),
    (GOOD.replace('z = [10.0, -100.0]', 'z = [-100.0, 10.0]'), r"formation\.z"),
    (GOOD.replace("radius = 6800e3", "radius = 6000e3"), r"orbit\.radius"),
    (GOOD + "[control]\nkp_n2 = [4.0]\nkp = [1e-6]\n", r"control\.kp"),
    (GOOD + "[control]\nalong_track = 'sideways'\n", r"control\.along_track"),
    (GOOD + "[perturbation]\noffsets = [[0, 0, 0, 0, 0, 0]]\n", r"perturbation\.offsets"),
    (GOOD + "[reconfiguration]\ndamping = 0.5\n", r"reconfiguration\.z1_final"),
])
def test_bad_problem_file_names_the_field(tmp_path, text, field):
    with pytest.raises(mx.ProblemFileError, match=field):
        load_problem(_write(tmp_path, text))


def test_infeasible_positions_problem_names_the_rule(tmp_path):
    text = """
source = "Sec. II.B.1, Eq. (6)"
[orbit]
radius = 6800e3
[formation]
kind = "positions"
masses = [1000.0, 100.0]
positions = [[10.0, 0.0, 0.0], [-100.0, 0.0, 0.0]]
links = [[0, 1]]
"""
    with pytest.raises(mx.ProblemFileError, match=r"formation\.positions.*attractive"):
        load_problem(_write(tmp_path, text))


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(mx.ProblemFileError, match="no such problem file"):
        load_problem(tmp_path / "nope.toml")
    with pytest.raises(mx.ProblemFileError, match="not valid TOML"):
        load_problem(_write(tmp_path, "source = [unclosed"))
