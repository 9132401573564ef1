"""The paper's Sec. V claims, each asserted from the nonlinear simulation.

Reference values are the paper's text of Sec. V (quoted per test); tolerances are
"the same order" where the paper's number depends on unstated settings (inclination,
start of the reference orbit, in-plane gain of Fig. 10).
"""

import json
import math
import os

import numpy as np
import pytest

from momex_opt.section5 import (CASES, growth_ratio, is_unstable, reproduce_section5, run_case,
                                section5_case)


@pytest.fixture(scope="module")
def summary(tmp_path_factory):
    out = tmp_path_factory.mktemp("section5")
    s = reproduce_section5(str(out))
    s["_dir"] = str(out)
    return s


def test_outputs_written(summary):
    for name in CASES:
        assert os.path.getsize(os.path.join(summary["_dir"], f"{name}.png")) > 10_000
    with open(os.path.join(summary["_dir"], "section5_summary.json")) as fh:
        data = json.load(fh)
    assert set(CASES) <= set(data)
    for name in CASES:   # figure paths relative to the results folder, which gets renamed
        assert data[name]["figure"] == f"{name}.png"
    # The PNGs are images of the size the figures were laid out at (figsize in inches
    # times 110 dpi, plots.plot_section5_case), decoded by Pillow, not blank.
    from PIL import Image
    size = {"fig4": (10, 7), "fig10": (8, 7)}
    for name in CASES:
        path = os.path.join(summary["_dir"], f"{name}.png")
        with open(path, "rb") as fh:
            assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
        with Image.open(path) as im:
            assert im.format == "PNG"
            w, h = size.get(name, (11, 4.5))
            assert im.size == (round(w * 110), round(h * 110)), name
            px = np.asarray(im.convert("RGB"))
        assert px.shape == (round(h * 110), round(w * 110), 3)
        assert (px < 128).any() and (px > 250).any()            # ink on a white page
        assert len(np.unique(px.reshape(-1, 3), axis=0)) > 50   # lines, text, colours
    # The JSON holds what reproduce_section5 returned (the numbers the other tests check)
    assert data["settings"]["radius_m"] == 6800e3 and data["settings"]["quick"] is False
    for name in CASES:
        assert data[name]["kp_over_n2"] == section5_case(name).kp_over_n2
        for key, value in summary[name].items():
            got = data[name][key]
            if isinstance(value, (bool, str)) or value is None:
                assert got == value, (name, key)
            elif isinstance(value, float) and math.isinf(value):
                assert got in ("inf", float("inf"), None), (name, key)
            else:
                np.testing.assert_allclose(np.asarray(got, float), np.asarray(value, float),
                                           rtol=1e-15, atol=0, err_msg=f"{name}.{key}")


def test_fig4_stable_and_z_amplitude(summary):
    f = summary["fig4"]
    # Sec. V: "periodic behavior indicative of a neutrally stable system"
    assert not f["unstable_by_growth_criterion"] and f["growth_ratio"] < 1.5
    # "The displacement for satellite 1 is an oscillation with magnitude equal to the
    # initial perturbation of 0.01 m" (Eq. 46, Eq. 23): within 5 %
    assert 0.01 <= f["max_outofplane_deviation_m"][0] < 0.0105
    # "coupled dynamics induce a small oscillation in satellite 2"
    assert 0 < f["max_outofplane_deviation_m"][1] < f["max_outofplane_deviation_m"][0]
    # "amplitude [of satellite 1] about an order of magnitude less than satellite 2"
    ratio = f["max_inplane_deviation_m"][1] / f["max_inplane_deviation_m"][0]
    assert 3 < ratio < 30


def test_fig5_unstable_and_z_flip(summary):
    f = summary["fig5"]
    # "Unstable behavior is clear in both the in-plane and out-of-plane trajectories"
    assert f["unstable_by_growth_criterion"]
    # "switches ... to the only other equilibrium z1 = -10 m, z2 = 100 m": the run
    # passes within 1 m (1 % of the 110 m separation) of the mirrored equilibrium
    assert f["min_distance_to_mirrored_z_m"] < 1.0


def test_fig6_j2_larger_but_bounded(summary):
    f4, f6 = summary["fig4"], summary["fig6"]
    # "amplitudes of both the in-plane and out-of-plane excursions ... significantly
    # increased (as compared with Fig. 4), but the system still exhibits Lyapunov-stable
    # behavior" -- bounded at the default settings (45 deg, j2_mean start)
    assert not f6["unstable_by_growth_criterion"]
    assert min(np.divide(f6["max_inplane_deviation_m"], f4["max_inplane_deviation_m"])) > 3
    # "maximum deviation of 0.07 m away from the nominal value of 10 m": same order
    # (factor 2; the paper's inclination and reference start are not stated)
    assert 0.035 < f6["max_outofplane_deviation_m"][0] < 0.14


def test_fig7_higher_gain_reduces_deviation(summary):
    f6, f7 = summary["fig6"], summary["fig7"]
    # "In-plane deviations ... are reduced by an order of magnitude" (we require > 5x)
    for a, b in zip(f6["max_inplane_deviation_m"], f7["max_inplane_deviation_m"]):
        assert b < a / 5
    # "maximum out-of-plane deviations are reduced" (the paper: "by a fifth")
    assert f7["max_outofplane_deviation_m"][0] < f6["max_outofplane_deviation_m"][0]


def test_fig8_j2_depends_on_inclination(summary):
    # The paper shows Fig. 8 (13.01 n^2, J2) stable, 0.01 n^2 above the J2-free bound.
    # Here, at the default 45 deg / j2_mean, J2 lifts the bound above 13.01 n^2 and the
    # run grows (docs/j2_gain_study.md); near-polar, J2 lowers it and the run is bounded.
    # Reported as found, not tuned to match the figure.
    assert summary["fig8"]["unstable_by_growth_criterion"]
    polar = run_case("fig8", inclination=math.radians(90.0))
    assert polar.success and not is_unstable(polar)


def test_fig9_five_craft_below_bound_unstable(summary):
    # "Figure 9 ... shows unstable behavior associated with the gain Kp = 12.99 n^2"
    assert summary["fig9"]["unstable_by_growth_criterion"]


def test_fig10_reconfiguration_matches_analytic(summary):
    f = summary["fig10"]
    # final positions z1f = 20 m, z2f = -200 m (Sec. V, Eq. 9); 4 orbits after the switch
    # with K_D = 0.5 the transient has decayed by exp(-0.5 * 2 pi * 4) ~ 4e-6
    np.testing.assert_allclose(f["final_z_m"], [20.0, -200.0], atol=0.5)
    # "maximum difference ... 0.06 m for satellite 1 and 0.15 m for satellite 2":
    # same order (0.2x to 5x); the paper notes they depend on the initial perturbation
    for got, paper in zip(f["max_sim_vs_analytic_m"], (0.06, 0.15)):
        assert paper / 5 < got < paper * 5


def test_five_craft_bound_without_j2():
    # Eq. (38): Kp > 13 n^2 for five equal masses. Without J2 the nonlinear simulation
    # brackets it: 13.01 n^2 bounded, 12.99 n^2 growing (Figs. 8-9 settings minus J2).
    stable = run_case("fig8", j2=False)
    unstable = run_case("fig9", j2=False)
    assert not is_unstable(stable) and growth_ratio(stable) < 1.5
    assert is_unstable(unstable)
    # "the collinear formation stays within 0.3 deg of the nominal orientation"
    top = stable.hill[:, 0, :3] - stable.hill[:, 4, :3]
    tilt = np.degrees(np.arctan2(np.linalg.norm(top[:, :2], axis=1), top[:, 2]))
    assert tilt.max() < 0.3
