"""Figures people can read: no offset tick labels, small motions as deviations from the
nominal, keys for the formation plots (issue 11, item 6).

References are derived here from the inputs: the nominal positions of the problem
files, the masses and forces of the formation, Eq. (41)/(43) on the run's times.
"""

from pathlib import Path
import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.collections  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.quiver  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import momex_opt as mx  # noqa: E402
from momex_opt import plots, section5  # noqa: E402
from momex_opt.problems import load_problem  # noqa: E402

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
PREFIX = {"": 1.0, "m": 1e3, "\u00b5": 1e6, "n": 1e9}


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def unit_factor(label, unit):
    """The factor a label's unit applies to SI data: "(mm)" -> 1e3 for unit "m"."""
    m = re.search(r"\((\S*?)" + re.escape(unit) + r"\)\s*$", label)
    assert m, f"no unit {unit!r} at the end of label {label!r}"
    return PREFIX[m.group(1)]


@pytest.fixture(scope="module")
def runs():
    """Every Sec. V case, 2 orbits (Fig. 10: 2.5, so the Eq. (39) law has switched on)."""
    return {name: section5.run_case(name, orbits=2.5 if name == "fig10" else 2.0)
            for name in section5.CASES}


@pytest.fixture(scope="module")
def reconfiguration():
    from momex_opt.ocp import ReconfigurationProblem, solve_reconfiguration

    orbit = mx.Orbit(6800e3)
    start = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], orbit)
    target = mx.chain_equilibrium_from_positions([1000.0, 100.0], [20.0, -200.0], orbit)
    dev = np.zeros((2, 6))
    dev[0, 0] = 1.0
    sol = solve_reconfiguration(ReconfigurationProblem(
        start, target, orbit.period, intervals=20, min_distance=5.0, initial_deviation=dev))
    assert sol.success
    return sol


def _figures(runs, reconfiguration):
    """(name, figure) for every figure function of momex_opt.plots."""
    orbit = mx.Orbit(6800e3)
    for stem in ("fig2a_circle_pairs", "fig2b_random_pairs", "fig2c_multi_circle_pairs",
                 "fig3_five_chains", "eq45_two_craft", "eq47_five_craft"):
        yield stem, plots.plot_formation(load_problem(PROBLEMS / f"{stem}.toml").equilibrium)
    yield "stable_gain_sets", plots.plot_stable_gain_sets(
        orbit, ratios=np.geomspace(0.3, 3.0, 9))
    for name, res in runs.items():
        za = section5.fig10_analytic(res)[0] if name == "fig10" else None
        yield name, plots.plot_section5_case(section5.section5_case(name), res, za)
        if name in ("fig4", "fig9"):        # two and five satellites
            yield f"simulation_{name}", plots.plot_simulation(res, title=name)
    yield "reconfiguration", plots.plot_reconfiguration(reconfiguration)
    yield "trade", plots.plot_trade([
        {"duration_orbits": 1.0, "propellant_kg_m_s": 0.31, "success": True},
        {"duration_orbits": 0.5, "propellant_kg_m_s": 0.93, "success": True},
        {"duration_orbits": 0.25, "propellant_kg_m_s": None, "success": False}])


def test_no_axis_has_offset_text(runs, reconfiguration):
    """No '+1e1' offset and no '1e-7' multiplier on any axis of any figure."""
    seen = []
    for name, fig in _figures(runs, reconfiguration):
        fig.canvas.draw()
        for k, ax in enumerate(fig.axes):
            for axis in (ax.xaxis, ax.yaxis):
                text = axis.get_offset_text().get_text()
                assert text == "", f"{name}, axes {k}: offset text {text!r}"
            # labelled: y on every panel, x on the panel or one sharing its x axis
            assert ax.get_ylabel(), f"{name}, axes {k}: no y label"
            assert any(a.get_xlabel() for a in ax.get_shared_x_axes().get_siblings(ax)), (
                f"{name}, axes {k}: no x label")
        seen.append(name)
        plt.close(fig)
    assert len(seen) == 6 + 1 + len(section5.CASES) + 2 + 2


def test_unit_scale_brings_values_to_readable_ticks():
    # hand values: the SI prefix that brings the peak into [1, 1000)
    assert plots._unit_scale([0.0, -0.5], "m") == (1e3, "mm")
    assert plots._unit_scale([0.05], "m") == (1e3, "mm")
    assert plots._unit_scale(3e-7, "m/s$^2$") == (1e9, "nm/s$^2$")
    assert plots._unit_scale(3e-6, "m/s$^2$") == (1e6, "\u00b5m/s$^2$")
    assert plots._unit_scale([2e-11], "N") == (1e12, "$10^{-12}$ N")
    assert plots._unit_scale([0.0, np.nan], "m") == (1.0, "m")
    assert plots._unit_scale([250.0], "m") == (1.0, "m")
    assert plots._unit_scale([2500.0], "m") == (1e-3, "km")


def test_fig9_z_panel_is_the_deviation_from_the_nominal(runs):
    res = runs["fig9"]
    # the nominal: problems/eq47_five_craft.toml (the Sec. V five-craft chain)
    z_nominal = load_problem(PROBLEMS / "eq47_five_craft.toml").equilibrium.positions[:, 2]
    fig = plots.plot_section5_case(section5.section5_case("fig9"), res)
    fig.canvas.draw()
    ax = fig.axes[1]
    assert "deviation" in ax.get_ylabel()
    factor = unit_factor(ax.get_ylabel(), "m")
    lines = ax.get_lines()
    assert len(lines) == 5
    orbits = res.t / (2 * np.pi / res.equilibrium.orbit.n)
    dev = res.hill[:, :, 2] - z_nominal
    for i, line in enumerate(lines):
        np.testing.assert_allclose(line.get_xdata(), orbits, rtol=1e-12)
        np.testing.assert_allclose(line.get_ydata(), factor * dev[:, i], rtol=1e-12,
                                   atol=1e-9 * factor)
    # readable: the drift fills the panel (absolute z spanned 40 m for a sub-metre drift)
    lo, hi = ax.get_ylim()
    assert hi - lo < 1.5 * factor * np.ptp(dev)
    # and the in-plane panel is the deviation from (x*, y*) = (0, 10 m) too
    ref = load_problem(PROBLEMS / "eq47_five_craft.toml").equilibrium.positions
    ax0 = fig.axes[0]
    f0 = unit_factor(ax0.get_xlabel(), "m")
    for i, line in enumerate(ax0.get_lines()):
        np.testing.assert_allclose(line.get_xdata(), f0 * (res.hill[:, i, 1] - ref[i, 1]),
                                   rtol=1e-12, atol=1e-9 * f0)
        np.testing.assert_allclose(line.get_ydata(), f0 * (res.hill[:, i, 0] - ref[i, 0]),
                                   rtol=1e-12, atol=1e-9 * f0)


def test_fig4_and_fig10_panels(runs):
    # Fig. 4: z of each satellite as the deviation; thrust scaled, not multiplied
    res = runs["fig4"]
    z_nominal = load_problem(PROBLEMS / "eq45_two_craft.toml").equilibrium.positions[:, 2]
    fig = plots.plot_section5_case(section5.section5_case("fig4"), res)
    for ax, i in ((fig.axes[2], 0), (fig.axes[3], 1)):
        f = unit_factor(ax.get_ylabel(), "m")
        np.testing.assert_allclose(ax.get_lines()[0].get_ydata(),
                                   f * (res.hill[:, i, 2] - z_nominal[i]), rtol=1e-12,
                                   atol=1e-9 * f)
    ax = fig.axes[1]
    f = unit_factor(ax.get_ylabel(), "m/s$^2$")
    np.testing.assert_allclose(ax.get_lines()[0].get_ydata(), f * res.thrust[:, 0, 0],
                               rtol=1e-12)
    assert f > 1          # the PD thrust is well below 1 m/s^2
    # Fig. 10: absolute z (a 10 m and 100 m move) and a panel of simulation - analytic,
    # the analytic curves recomputed here from Eq. (41)/(43) after the switch at 1 orbit
    res = runs["fig10"]
    za = section5.fig10_analytic(res)[0]
    fig = plots.plot_section5_case(section5.section5_case("fig10"), res, za)
    T = res.equilibrium.orbit.period
    after = res.t >= T
    z1, z2 = mx.reconfiguration_response(res.t[after] - T, 10.0, 20.0, 1000.0, 100.0,
                                         res.equilibrium.n, 0.5)
    ref = np.tile([10.0, -100.0], (res.t.size, 1))
    ref[after, 0], ref[after, 1] = z1, z2
    ax = fig.axes[2]
    f = unit_factor(ax.get_ylabel(), "m")
    for i, line in enumerate(ax.get_lines()):
        np.testing.assert_allclose(line.get_ydata(), f * (res.hill[:, i, 2] - ref[:, i]),
                                   rtol=1e-9, atol=1e-9 * f)
    np.testing.assert_allclose(fig.axes[0].get_lines()[0].get_ydata(), res.hill[:, 0, 2])


@pytest.mark.parametrize("stem", ["fig2b_random_pairs", "fig3_five_chains"])
def test_fig2_keys_and_arrows_above_dots(stem):
    eq = load_problem(PROBLEMS / f"{stem}.toml").equilibrium
    dot_scale, arrow_scale = 0.4, 1500.0          # pt^2/kg, m/N
    fig = plots.plot_formation(eq, dot_scale=dot_scale, arrow_scale=arrow_scale)
    fig.canvas.draw()
    ax = fig.axes[0]
    # the dots: one per satellite, area proportional to mass
    dots = [c for c in ax.collections if isinstance(c, matplotlib.collections.PathCollection)
            and len(c.get_offsets()) == eq.nsats]
    assert len(dots) == 1
    np.testing.assert_allclose(dots[0].get_offsets(), eq.positions[:, 1:], rtol=1e-12)
    np.testing.assert_allclose(dots[0].get_sizes(), dot_scale * eq.masses, rtol=1e-12)
    # the arrows: two per active link, +-alpha, length alpha * arrow_scale, above the dots
    quivers = [c for c in ax.collections if isinstance(c, matplotlib.quiver.Quiver)]
    assert len(quivers) == 1
    q = quivers[0]
    alpha = eq.alpha[eq.alpha > 0]
    np.testing.assert_allclose(np.sort(np.abs(q.V)), np.sort(np.repeat(alpha, 2)),
                               rtol=1e-12)
    np.testing.assert_array_equal(q.U, 0.0)
    assert q.scale_units == "xy" and q.scale == pytest.approx(1 / arrow_scale, rel=1e-12)
    assert q.get_zorder() > dots[0].get_zorder()
    # the size key: 1-3 of the formation's masses, smallest and largest included, each
    # marker with the area of that mass's dot
    legend = ax.get_legend()
    assert legend is not None and legend.get_title().get_text() == "mass"
    keyed = []
    for text, handle in zip(legend.get_texts(), legend.legend_handles):
        m = re.fullmatch(r"(\S+) kg", text.get_text())
        assert m, text.get_text()
        value = float(m.group(1))
        nearest = eq.masses[np.argmin(np.abs(eq.masses - value))]
        assert abs(value - nearest) <= 5e-4 * nearest      # 4 significant digits
        assert handle.get_markersize() ** 2 == pytest.approx(dot_scale * nearest, rel=1e-12)
        keyed.append(nearest)
    distinct = np.unique(np.round(eq.masses, 6))
    assert len(keyed) == min(len(distinct), 3)
    assert min(keyed) == pytest.approx(eq.masses.min()) and \
        max(keyed) == pytest.approx(eq.masses.max())
    # the arrow key: the reference arrow of the same quiver, its label stating its force
    keys = [a for a in ax.artists if isinstance(a, matplotlib.quiver.QuiverKey)]
    assert len(keys) == 1 and keys[0].Q is q
    m = re.fullmatch(r"(\S+) (\S?)N force", keys[0].text.get_text())
    assert m, keys[0].text.get_text()
    stated = float(m.group(1)) / PREFIX[m.group(2)]
    assert stated == pytest.approx(keys[0].U, rel=1e-12)
    assert alpha.max() / 2.5 < keys[0].U <= alpha.max()       # the 1-2-5 value below max


def test_labels_use_mathtext(runs):
    fig = plots.plot_stable_gain_sets(mx.Orbit(6800e3), ratios=np.geomspace(0.5, 2.0, 5))
    assert fig.axes[0].get_ylabel() == "$K_p / n^2$"
    fig = plots.plot_section5_case(section5.section5_case("fig6"), runs["fig6"])
    assert "$K_p$" in fig._suptitle.get_text() and "$n^2$" in fig._suptitle.get_text()
    assert "n^2" not in fig._suptitle.get_text().replace("$n^2$", "")
