"""MPC against the paper's PD (issue 10 item 4): the table is recomputed from the runs
it made, the thrust bound holds in the simulator's record, and the quick run says so."""

import json
import math

import matplotlib
import numpy as np
import pytest

from momex_opt.exceptions import InputError
from momex_opt.mpc.comparison import compare_mpc_pd
from momex_opt.section5 import eq45_case, eq47_case

from conftest import mean_motion

T_MAX = 3e-5                                       # m/s^2, docs/mpc.md
#: nominal positions typed from Eq. (45) and Eq. (47) (y = 10 m for every satellite)
POSITIONS = {"eq45": np.array([[0, 10, 10], [0, 10, -100]], float),
             "eq47": np.array([[0, 10, z] for z in (20, 10, 0, -10, -20)], float)}
PERIOD = 2 * math.pi / mean_motion(6800e3)         # Kepler, r = 6800 km


@pytest.fixture(scope="module")
def quick():
    return compare_mpc_pd({"eq45": (*eq45_case(), (4.01, 8.0)),
                           "eq47": (*eq47_case(), (13.01,))}, orbits=1.0, quick=True)


def test_rows_are_the_paper_laws(quick):
    laws = [(r["case"], r["law"]) for r in quick.rows]
    assert laws == [("eq45", "PD 4.01 n^2"), ("eq45", "PD 8 n^2"), ("eq45", "MPC quadratic"),
                    ("eq45", "MPC L1"), ("eq45", "MPC deadband 1 m"),
                    ("eq47", "PD 13.01 n^2"), ("eq47", "MPC quadratic"), ("eq47", "MPC L1"),
                    ("eq47", "MPC deadband 1 m")]
    assert all(r["success"] for r in quick.rows)


def test_propellant_per_orbit_recomputed_from_the_runs(quick):
    for r in quick.rows:
        res = quick.results[r["case"], r["law"]]
        assert res.t[-1] == pytest.approx(PERIOD, rel=1e-6)       # one orbit flown
        assert r["delta_v_per_orbit_m_s"] == pytest.approx(res.delta_v.sum() / 1.0, rel=1e-12)
        if r["kind"] == "pd":
            # independent: the integral of |u| over the sampled thrust (trapezoid rule,
            # 100 samples per orbit of a smooth continuous-PD thrust: better than 1 %)
            u = np.linalg.norm(res.thrust, axis=2)
            dv = np.trapezoid(u, res.t, axis=0).sum()
            assert r["delta_v_per_orbit_m_s"] == pytest.approx(dv, rel=1e-2)


def test_peak_deviation_from_the_nominal_positions(quick):
    for r in quick.rows:
        res = quick.results[r["case"], r["law"]]
        dev = res.hill[:, :, :3] - POSITIONS[r["case"]]
        assert r["peak_inplane_m"] == pytest.approx(np.abs(dev[:, :, :2]).max(), rel=1e-12)
        assert r["peak_z_m"] == pytest.approx(np.abs(dev[:, :, 2]).max(), rel=1e-12)


def test_mpc_thrust_within_the_bound(quick):
    for r in quick.rows:
        res = quick.results[r["case"], r["law"]]
        norm = np.linalg.norm(res.thrust, axis=2).max()
        assert norm <= T_MAX * (1 + 1e-12)                       # every law, same bound
        if r["kind"] == "mpc":
            assert norm > 0
            assert r["steps"] == math.ceil(PERIOD / 60.0)        # one QP per 60 s
            assert 0 <= r["fallbacks"] <= r["steps"]
            assert res.settings["control_period"] == 60.0


def test_quick_is_marked_and_json_ready(quick):
    d = json.loads(json.dumps(quick.to_dict()))
    assert d["quick"] is True and "10-orbit" in d["skipped"]
    assert (d["orbits"], d["dt_s"], d["horizon"], d["thrust_max_m_s2"]) == (1.0, 60.0, 20, T_MAX)
    assert len(d["rows"]) == 9


def test_figure_has_labelled_panels(quick):
    fig = quick.plot()
    assert isinstance(fig, matplotlib.figure.Figure)
    axes = fig.get_axes()
    assert len(axes) == 4
    assert "mm/s" in axes[0].get_ylabel() and "(m)" in axes[2].get_ylabel()
    assert [t.get_text() for t in axes[0].get_xticklabels()][0] == "PD 4.01 $n^2$"
    matplotlib.pyplot.close(fig)


@pytest.mark.parametrize("kw, field", [({"orbits": 0.0}, "orbits"),
                                       ({"orbits": float("nan")}, "orbits")])
def test_bad_settings(kw, field):
    with pytest.raises(InputError, match=field):
        compare_mpc_pd({"eq45": (*eq45_case(), (4.01,))}, **kw)


def test_bad_case():
    with pytest.raises(InputError, match="cases"):
        compare_mpc_pd({"eq45": eq45_case()})
    with pytest.raises(InputError, match="cases"):
        compare_mpc_pd({})


@pytest.mark.slow
def test_reproduce_quick_writes_the_comparison(tmp_path):
    from pathlib import Path

    from momex_opt.reproduce import reproduce
    root = Path(__file__).resolve().parents[1]
    folder = reproduce(out=tmp_path, problems_dir=root / "problems", progress=None, quick=True)
    d = json.loads((folder / "mpc_comparison.json").read_text())
    assert d["quick"] is True and d["orbits"] == 1.0 and len(d["rows"]) == 9
    assert (folder / "mpc_comparison.png").stat().st_size > 0
    s = json.loads((folder / "summary.json").read_text())
    assert "mpc_comparison.png" in s["figures"] and s["mpc_comparison"]["quick"] is True
