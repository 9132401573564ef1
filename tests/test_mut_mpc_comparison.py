"""compare_mpc_pd on a short run (mutation survivors of issue 13, momex_opt.mpc.comparison).

tests/test_mpc_comparison.py flies the full quick table (nine one-orbit runs in a module
fixture, ~20 s); these fly 0.03 orbit (3 MPC samples) so that every mutant of the
comparison meets a test within its time limit. The reference of each row is the same
law flown here by ``simulate`` with the settings the docstring names (Euclidean thrust
bound, ``control_period = dt``), and figures recomputed from that run.
"""

import math

import matplotlib
import numpy as np
import pytest

from momex_opt.exceptions import InputError
from momex_opt.mpc import MPCController
from momex_opt.mpc.comparison import compare_mpc_pd
from momex_opt.section5 import eq45_case
from momex_opt.sim import DEFAULT_INCLINATION, PDController, simulate

from conftest import mean_motion

ORBITS, DT, H, T, DB, INC = 0.03, 60.0, 3, 2e-5, 0.7, 0.5
N2 = mean_motion(6800e3) ** 2
PERIOD = 2 * math.pi / mean_motion(6800e3)
#: Eq. (45) positions, typed
POS = np.array([[0.0, 10.0, 10.0], [0.0, 10.0, -100.0]])
LAWS = ["PD 4.01 n^2", "MPC quadratic", "MPC L1", f"MPC deadband {DB:g} m"]


@pytest.fixture(scope="module")
def short():
    lines = []
    eq, p = eq45_case()
    c = compare_mpc_pd({"eq45": (eq, p, (4.01,))}, orbits=ORBITS, dt=DT, horizon=H,
                       thrust_max=T, deadband=DB, j2=False, inclination=INC,
                       progress=lines.append)
    return c, lines


def _fly(law):
    """The row's law flown here with simulate, the comparison's settings."""
    eq, p = eq45_case()
    kw = dict(orbits=ORBITS, perturbation=p, j2=False, inclination=INC, max_thrust=T)
    if law.startswith("PD"):
        return simulate(eq, controller=PDController(4.01 * N2), **kw)
    extra = {"MPC quadratic": {}, "MPC L1": {"cost": "l1"}}.get(law, {"deadband": DB})
    ctrl = MPCController(eq, DT, horizon=H, thrust_max=T, thrust_norm="euclidean", **extra)
    return simulate(eq, controller=ctrl, control_period=DT, **kw)


def test_short_rows_name_each_law_and_its_settings(short):
    c, _ = short
    assert [(r["case"], r["law"], r["kind"]) for r in c.rows] == \
        [("eq45", LAWS[0], "pd")] + [("eq45", law, "mpc") for law in LAWS[1:]]
    assert c.rows[0]["kp_n2"] == 4.01 and "cost" not in c.rows[0]
    assert [(r["cost"], r["deadband_m"]) for r in c.rows[1:]] == \
        [("quadratic", None), ("l1", None), ("quadratic", DB)]
    assert set(c.results) == {("eq45", law) for law in LAWS}


@pytest.mark.parametrize("law", LAWS)
def test_each_row_is_the_law_flown_with_the_stated_settings(short, law):
    c, _ = short
    row = next(r for r in c.rows if r["law"] == law)
    res = c.results["eq45", law]
    ref = _fly(law)
    np.testing.assert_array_equal(res.thrust, ref.thrust)
    assert res.settings == ref.settings
    dev = res.hill[:, :, :3] - POS
    assert row["delta_v_per_orbit_m_s"] == pytest.approx(res.delta_v.sum() / ORBITS, rel=1e-12)
    assert row["peak_inplane_m"] == np.abs(dev[:, :, :2]).max()
    assert row["peak_z_m"] == np.abs(dev[:, :, 2]).max()
    assert row["max_thrust_m_s2"] == np.linalg.norm(res.thrust, axis=2).max()
    assert row["success"] is True and row["status"] == "completed"
    assert row["orbits_flown"] == pytest.approx(ORBITS, rel=1e-9)
    assert res.t[-1] == pytest.approx(ORBITS * PERIOD, rel=1e-9)
    if law.startswith("MPC"):
        log = res.controller_logs["mpc"]
        assert row["steps"] == math.ceil(ORBITS * PERIOD / DT) == len(log) == 3
        assert row["fallbacks"] == sum(log.fallback) == 0
        assert row["solve_time_median_s"] == float(np.median(log.solve_time))
        assert row["solve_time_p99_s"] == float(np.percentile(log.solve_time, 99))
    else:
        assert "steps" not in row and res.controller_logs == {}


def test_short_settings_and_progress_lines(short):
    c, lines = short
    assert c.settings == {
        "orbits": ORBITS, "dt_s": DT, "horizon": H, "thrust_max_m_s2": T,
        "thrust_norm": "euclidean", "deadband_m": DB, "j2": False, "inclination_rad": INC,
        "pd": "continuous (Eq. 28, no rate term)", "z_control": "thrust (alpha_control=False)",
        "quick": False, "skipped": None}
    assert c.to_dict() == {**c.settings, "rows": c.rows}
    assert c.to_dict()["rows"][0] is not c.rows[0]          # copies
    assert lines == [f"  eq45 {r['law']}: {1e3 * r['delta_v_per_orbit_m_s']:.3g} mm/s per "
                     f"orbit, peak in-plane {r['peak_inplane_m']:.3g} m" for r in c.rows]


def test_quick_settings_say_what_is_skipped():
    eq, p = eq45_case()
    c = compare_mpc_pd({"eq45": (eq, p, ())}, orbits=0.02, quick=True)
    assert c.settings["quick"] is True
    assert c.settings["skipped"] == ("the 10-orbit runs of docs/mpc.md: every law flown 0.02 "
                                     "orbit(s) only, so the start-up transient weighs more and "
                                     "the numbers are not that table's")
    assert [r["law"] for r in c.rows] == LAWS[1:3] + ["MPC deadband 1 m"]   # defaults
    assert c.settings["deadband_m"] == 1.0 and c.settings["j2"] is True
    assert c.settings["thrust_max_m_s2"] == 3e-5 and c.settings["dt_s"] == 60.0
    assert c.settings["horizon"] == 20                   # module docstring: H = 20
    assert c.results["eq45", "MPC L1"].settings["inclination"] == DEFAULT_INCLINATION
    assert c.results["eq45", "MPC L1"].settings["j2"] is True
    fig = c.plot()
    assert fig._suptitle.get_text() == "quick run: " + c.settings["skipped"]
    matplotlib.pyplot.close(fig)


def test_short_plot_bars_labels_and_limits(short):
    c, _ = short
    fig = c.plot()
    (a0, a1) = fig.get_axes()
    assert tuple(fig.get_size_inches()) == (5.5, 7.0)
    dv = np.array([r["delta_v_per_orbit_m_s"] * 1e3 for r in c.rows])
    peak = np.array([r["peak_inplane_m"] for r in c.rows])
    for ax, vals, label in ((a0, dv, "$\\Delta v$ per orbit, all satellites (mm/s)"),
                            (a1, peak, "peak in-plane deviation (m)")):
        bars = ax.patches
        np.testing.assert_allclose([b.get_height() for b in bars], vals, rtol=1e-12)
        assert ax.get_ylim() == pytest.approx((0.0, 1.15 * vals.max()), rel=1e-12)
        assert ax.get_ylabel() == label
        assert [t.get_text() for t in ax.texts] == [f"{v:.3g}" for v in vals]
        assert all(t.get_fontsize() == 7 for t in ax.texts)
        ticks = ax.get_xticklabels()
        assert [t.get_text() for t in ticks] == ["PD 4.01 $n^2$"] + LAWS[1:]
        assert list(ax.get_xticks()) == [0, 1, 2, 3]
        assert all(t.get_rotation() == 25 and t.get_fontsize() == 8
                   and t.get_horizontalalignment() == "right" for t in ticks)
        gray, blue = (matplotlib.colors.to_rgba(n) for n in ("tab:gray", "tab:blue"))
        assert [b.get_facecolor() for b in bars] == [gray, blue, blue, blue]
        grid = ax.yaxis.get_gridlines()
        assert grid[0].get_visible() and grid[0].get_alpha() == 0.3
        assert not ax.xaxis.get_gridlines()[0].get_visible()
    assert a0.get_title() == f"eq45: {ORBITS:g} orbit(s), no J2, |u| <= {T:g} m/s$^2$"
    assert fig._suptitle is None                    # not a quick run
    matplotlib.pyplot.close(fig)


@pytest.mark.parametrize("orbits", [0, -1.0, math.inf, math.nan, "1", None])
def test_orbits_refused(orbits):
    eq, p = eq45_case()
    with pytest.raises(InputError) as e:
        compare_mpc_pd({"eq45": (eq, p, (4.01,))}, orbits=orbits)
    assert e.value.field == "orbits"
    assert str(e.value).startswith(f"orbits = {orbits!r}: must be a finite number > 0")


@pytest.mark.parametrize("cases", [{}, [("eq45", None)], None])
def test_cases_must_be_a_non_empty_dict(cases):
    with pytest.raises(InputError) as e:
        compare_mpc_pd(cases)
    assert e.value.field == "cases"
    assert str(e.value).startswith(
        "cases: give a dict {name: (equilibrium, perturbation, gains_n2)}")


@pytest.mark.parametrize("which", ["pair", "four", "no equilibrium", "text"])
def test_a_case_must_be_an_equilibrium_triple(which):
    eq, p = eq45_case()
    case = {"pair": (eq, p), "four": (eq, p, (4.01,), 1), "no equilibrium": (None, p, (4.01,)),
            "text": "eq45"}[which]
    with pytest.raises(InputError) as e:
        compare_mpc_pd({"x y": case})
    assert e.value.field == "cases['x y']"
    assert str(e.value).startswith(
        "cases['x y']: must be (Equilibrium, perturbation, gains_n2)")


def test_default_duration_is_ten_orbits():
    """The module docstring's settings: 10 orbits (the other defaults are flown in
    test_quick_settings_say_what_is_skipped)."""
    import inspect
    assert inspect.signature(compare_mpc_pd).parameters["orbits"].default == 10.0
