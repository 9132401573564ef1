"""Figures of SimulationResult and ReconfigurationSolution: panels, one line per satellite
or link, the plotted data equal to the result's arrays (scaled by the SI prefix the
label names), units in the labels, legends, no offset text on any axis."""

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.exceptions import InputError
from momex_opt.ocp import ReconfigurationProblem, solve_reconfiguration
from momex_opt.sim import PDController, simulate

ORBIT = mx.Orbit(radius=6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
#: what each SI prefix in a label means (independent of the plotting code's table)
PREFIX = {"": 1.0, "m": 1e-3, "µ": 1e-6, "n": 1e-9, "k": 1e3}


@pytest.fixture(autouse=True)
def agg(monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def run():
    p = np.zeros((2, 6))
    p[0, 1], p[0, 2], p[1, 0] = 0.01, 0.01, 0.01
    return simulate(PAIR, orbits=1, controller=PDController(4.01 * PAIR.n ** 2), perturbation=p)


@pytest.fixture(scope="module")
def solution():
    s = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], ORBIT)
    t = mx.chain_equilibrium_from_positions([1000.0, 100.0], [20.0, -200.0], ORBIT)
    dev = np.zeros((2, 6))
    dev[0, 0] = 1.0
    return solve_reconfiguration(ReconfigurationProblem(s, t, ORBIT.period, intervals=20,
                                                        min_distance=5.0,
                                                        initial_deviation=dev))


def unit_factor(label, base):
    """The factor data were multiplied by, read from a label ``"... (<prefix><base>)"``."""
    inside = label[label.rindex("(") + 1:label.rindex(")")]
    assert inside.endswith(base), (label, base)
    return 1.0 / PREFIX[inside[:-len(base)]]


def drawn(fig):
    fig.canvas.draw()
    for ax in fig.axes:
        assert ax.yaxis.get_offset_text().get_text() == ""
        assert ax.xaxis.get_offset_text().get_text() == ""


@pytest.mark.parametrize("kind, npanels, nlines, base", [
    ("deviation", 3, 2, "m"), ("thrust", 3, 2, "m/s$^2$"), ("alpha", 1, 1, "N"),
    ("delta_v", 1, 2, "m/s")])
def test_simulation_plot_kinds(run, kind, npanels, nlines, base):
    fig = run.plot(kind)
    drawn(fig)
    assert len(fig.axes) == npanels
    for ax in fig.axes:
        assert len(ax.get_lines()) == nlines
        assert "(" in ax.get_ylabel()
    assert fig.axes[-1].get_xlabel() == f"time (orbits of {ORBIT.period:.0f} s)"
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == (["link 1-2"] if kind == "alpha" else ["sat 1", "sat 2"])
    # the time axis is t / period; the data are the result's, scaled as the label says
    line = fig.axes[-1].get_lines()[1 if nlines > 1 else 0]
    np.testing.assert_array_equal(line.get_xdata(), run.t / ORBIT.period)
    ax = fig.axes[-1]
    f = unit_factor(ax.get_ylabel(), base)
    expect = {"deviation": run.hill[:, 1, 2] - PAIR.positions[1, 2],
              "thrust": run.thrust[:, 1, 2], "alpha": run.alpha[:, 0],
              "delta_v": run.delta_v_history[:, 1]}[kind]
    np.testing.assert_allclose(line.get_ydata() / f, expect, rtol=1e-12, atol=0)


def test_deviation_title_names_the_gain_in_units_of_n2(run):
    fig = run.plot("deviation")
    title = fig.axes[0].get_title()
    assert "$K_p = 4.01\\,n^2$" in title and "$K_d = 0\\,n$" in title
    assert "J2" in title and "45" in title
    # a run without a PD law has no gain in its title
    free = simulate(PAIR, orbits=0.1)
    assert "K_p" not in free.plot("deviation").axes[0].get_title()


def test_deviation_scaling_of_a_millimetre_run(run):
    # y deviations here are tens of mm: the panel is in mm, ticks without offset
    fig = run.plot("deviation")
    drawn(fig)
    y = np.abs(run.deviation[:, :, 1]).max()
    assert 1e-3 <= y < 1.0
    assert fig.axes[1].get_ylabel().endswith("(mm)")


def test_time_in_seconds_and_given_axes(run):
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(3, 1)
    out = run.plot("thrust", ax=axes, time="s")
    assert out is fig and axes[-1].get_xlabel() == "time (s)"
    np.testing.assert_array_equal(axes[0].get_lines()[0].get_xdata(), run.t)
    fig1, ax1 = plt.subplots()
    assert run.plot("alpha", ax=ax1) is fig1


def test_bad_plot_arguments_are_refused(run):
    import matplotlib.pyplot as plt
    with pytest.raises(InputError, match="kind = 'orbit': must be one of"):
        run.plot("orbit")
    with pytest.raises(InputError, match="time = 'h': must be one of"):
        run.plot("alpha", time="h")
    _, ax = plt.subplots()
    with pytest.raises(InputError, match="draws 3 panel"):
        run.plot("deviation", ax=ax)


@pytest.mark.parametrize("kind, npanels", [("trajectory", 1), ("alpha", 1), ("thrust", 3)])
def test_solution_plot_kinds(solution, kind, npanels):
    fig = solution.plot(kind)
    drawn(fig)
    assert len(fig.axes) == npanels
    nlines = 1 if kind == "alpha" else 2
    for ax in fig.axes:
        assert len(ax.get_lines()) == nlines
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == (["link 1-2"] if kind == "alpha" else ["sat 1", "sat 2"])
    ax = fig.axes[0]
    if kind == "trajectory":
        assert ax.get_xlabel().startswith("y, along-track (") and "radial" in ax.get_ylabel()
        line = ax.get_lines()[0]
        fx, fy = unit_factor(ax.get_xlabel(), "m"), unit_factor(ax.get_ylabel(), "m")
        np.testing.assert_allclose(line.get_xdata() / fx, solution.hill[:, 0, 1], rtol=1e-12)
        np.testing.assert_allclose(line.get_ydata() / fy, solution.hill[:, 0, 0], rtol=1e-12)
    else:
        # held controls: a step line over the K+1 node times, last value repeated
        line = ax.get_lines()[0]
        data = solution.alpha[:, 0] if kind == "alpha" else solution.thrust[:, 0, 0]
        f = unit_factor(ax.get_ylabel(), "N" if kind == "alpha" else "m/s$^2$")
        np.testing.assert_allclose(line.get_ydata() / f, np.append(data, data[-1]),
                                   rtol=1e-12)
        assert line.get_drawstyle() == "steps-post"
        assert fig.axes[-1].get_xlabel().startswith("time (orbits")
