"""Reconfiguration solution files, tables and figures (mutation survivors of issue 13,
momex_opt.ocp.io).

No solver runs here: the solution is built by hand from numbers drawn in the test, so
every stored, tabulated and drawn value is compared with the array it came from (row by
row in plain Python loops), each refusal of a read by its whole message, and each
figure by its own line data, labels and title.
"""

import json

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import xarray as xr  # noqa: E402

import momex_opt as mx  # noqa: E402
from momex_opt.exceptions import InputError  # noqa: E402
from momex_opt.ocp import ReconfigurationProblem, ReconfigurationSolution  # noqa: E402
from momex_opt.ocp import io as oio  # noqa: E402
from momex_opt.sim import io as simio  # noqa: E402
from momex_opt.status import SolveStatus  # noqa: E402

ORB = mx.Orbit(6800e3)
THREE = mx.chain_equilibrium_from_positions([1000.0, 100.0, 10.0], [10.0, -50.0, -500.0], ORB)
HALF = mx.chain_equilibrium_from_positions([1000.0, 100.0, 10.0], [5.0, -25.0, -250.0], ORB)
K, N, L = 3, 3, 2
SCALARS = dict(success=True, message="converged", propellant=1.25, objective=2.5,
               violations={"dynamics_m": 1e-9, "count": 2}, tolerances={"dynamics_m": 1e-6},
               iterations=7, solve_time=0.5, method="scp", history=[{"it": 1, "obj": 3.0}],
               kkt={"stationarity": 1e-8}, extra={"note": "hand-made"})


def _solution(problem=True, **kw):
    rng = np.random.default_rng(13)
    hill = rng.normal(size=(K + 1, N, 6)) * [3.0, 4e3, 5.0, 1e-3, 2e-3, 3e-3]
    fields = dict(SCALARS, status=SolveStatus.SOLVED, t=np.linspace(0.0, 3000.0, K + 1),
                  hill=hill, alpha=rng.uniform(0.0, 0.02, size=(K, L)),
                  thrust=rng.normal(scale=2e-6, size=(K, N, 3)),
                  delta_v=rng.uniform(0.0, 1e-2, size=N))
    if problem:
        fields["problem"] = ReconfigurationProblem(THREE, HALF, 3000.0, intervals=K,
                                                   alpha_max=1.0, isp=300.0,
                                                   min_distance=5.0)
    fields.update(kw)
    return ReconfigurationSolution(**fields)


@pytest.fixture(scope="module")
def sol():
    return _solution()


@pytest.fixture(scope="module")
def saved(sol, tmp_path_factory):
    path = tmp_path_factory.mktemp("sol") / "sol.nc"
    sol.save(path)
    return path


def _rewrite(good, tmp_path, edit, name="bad.nc"):
    ds = xr.open_dataset(good, engine="h5netcdf", mask_and_scale=False).load()
    ds = edit(ds)
    path = tmp_path / name
    ds.to_netcdf(path, engine="h5netcdf")
    return path


def _refused(path, what):
    with pytest.raises(InputError) as e:
        ReconfigurationSolution.load(path)
    assert e.value.field == "path"
    assert str(e.value) == f"{path}: {what}"


# ------------------------------------------------------------------ the file
def test_round_trip_bit_for_bit(sol, saved):
    back = ReconfigurationSolution.load(saved)
    for name in ("t", "hill", "alpha", "thrust", "delta_v"):
        a, b = getattr(sol, name), getattr(back, name)
        assert b.dtype == np.float64 and a.tobytes() == b.tobytes(), name
    assert back.status is SolveStatus.SOLVED
    for name, value in SCALARS.items():
        assert getattr(back, name) == value and type(getattr(back, name)) is type(value), name
    p, q = sol.problem, back.problem
    for name in oio._PROBLEM_FIELDS:
        a, b = getattr(p, name), getattr(q, name)
        if isinstance(a, np.ndarray):
            assert a.tobytes() == b.tobytes(), name
        else:
            assert a == b and type(a) is type(b), name
    for a, b in ((p.start, q.start), (p.target, q.target)):
        for name in ("masses", "positions", "links", "alpha"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        assert a.orbit == b.orbit


def test_round_trip_without_a_problem(tmp_path):
    s = _solution(problem=False, success=False, status=SolveStatus.MAX_ITER, iterations=0)
    path = s.save(tmp_path / "bare.nc")
    back = ReconfigurationSolution.load(path)
    assert back.problem is None and back.status is SolveStatus.MAX_ITER
    assert back.success is False and back.iterations == 0
    assert "problem" not in xr.open_dataset(path, engine="h5netcdf").attrs


def test_xarray_layout(sol):
    ds = oio.solution_to_xarray(sol)
    assert dict(ds.sizes) == {"node": K + 1, "interval": K, "satellite": N, "link": L,
                              "state": 6, "axis": 3, "end": 2}
    for dim, size in (("node", K + 1), ("interval", K), ("satellite", N), ("link", L)):
        assert ds[dim].dtype == np.int64 and ds[dim].values.tolist() == list(range(size))
    assert ds["state"].values.tolist() == ["x", "y", "z", "vx", "vy", "vz"]
    assert ds["state_units"].values.tolist() == ["m", "m", "m", "m/s", "m/s", "m/s"]
    assert ds["axis"].values.tolist() == ["x", "y", "z"]
    assert ds["t"].dims == ("node",) and ds["hill"].dims == ("node", "satellite", "state")
    assert ds["alpha"].dims == ("interval", "link")
    assert ds["thrust"].dims == ("interval", "satellite", "axis")
    assert ds["delta_v"].dims == ("satellite",)
    for name in ("t", "hill", "alpha", "thrust", "delta_v"):
        np.testing.assert_array_equal(ds[name].values, getattr(sol, name))
    units = {"t": "s", "hill": "m (x, y, z), m/s (vx, vy, vz)", "alpha": "N",
             "thrust": "m/s^2", "delta_v": "m/s"}
    assert {k: ds[k].attrs["units"] for k in units} == units
    assert ds["t"].attrs["long_name"] == "node times"
    assert ds["hill"].attrs["long_name"] == "Hill-frame node states"
    assert ds["alpha"].attrs["long_name"] == "exchange force on each interval (held)"
    assert ds["thrust"].attrs["long_name"] == "thrust acceleration on each interval"
    a = ds.attrs
    assert a["momex_opt_format"] == "momex_opt.ReconfigurationSolution"
    assert a["momex_opt_format_version"] == 1
    assert (a["status"], a["message"], a["objective_value"], a["objective_unit"]) == (
        "solved", "converged", 2.5, "kg")
    assert "numpy" in json.loads(a["versions"])
    assert simio.loads(a["fields"]) == SCALARS
    stored = simio.loads(a["problem"])
    assert sorted(stored) == sorted(oio._PROBLEM_FIELDS)
    assert stored["duration"] == 3000.0 and stored["isp"] == 300.0
    np.testing.assert_array_equal(ds["start_positions"].values, THREE.positions)
    np.testing.assert_array_equal(ds["target_positions"].values, HALF.positions)
    np.testing.assert_array_equal(ds["target_alpha"].values, HALF.alpha)


def test_xarray_without_a_problem_has_no_unit_and_no_equilibria():
    ds = oio.solution_to_xarray(_solution(problem=False))
    assert ds.attrs["objective_unit"] == ""
    assert "problem" not in ds.attrs
    assert not [v for v in ds.variables if v.startswith(("start_", "target_"))]


def test_a_field_without_a_file_form_is_named():
    with pytest.raises(InputError) as e:
        oio.solution_to_xarray(_solution(extra={"f": object()}))
    assert e.value.field == "solution"
    assert str(e.value) == "the solution holds a builtins.object, which has no file form"


# ------------------------------------------------------------------ refusals of a read
def _attr(name, value):
    def edit(ds):
        ds.attrs[name] = value
        return ds
    return edit


def _fields(**kw):
    f = dict(SCALARS, **kw)
    return _attr("fields", simio.dumps(f))


def test_an_empty_interval_dimension_is_refused(saved, tmp_path):
    path = _rewrite(saved, tmp_path, lambda ds: ds.isel(interval=slice(0, 0), node=slice(0, 1)))
    _refused(path, "dimension 'interval' is empty: a solution has at least one interval")


def test_one_node_more_than_intervals(saved, tmp_path):
    path = _rewrite(saved, tmp_path, lambda ds: ds.isel(node=slice(0, K)))
    _refused(path, f"{K} nodes for {K} intervals (expected one more node than intervals)")
    path = _rewrite(saved, tmp_path, lambda ds: ds.isel(interval=slice(0, K - 2)), "b.nc")
    # the problem's 3 intervals are checked after the node count
    _refused(path, f"{K + 1} nodes for {K - 2} intervals (expected one more node than "
             f"intervals)")


def test_unknown_status(saved, tmp_path):
    path = _rewrite(saved, tmp_path, _attr("status", "exploded"))
    _refused(path, f"status 'exploded' is not one of {[s.value for s in SolveStatus]}")


@pytest.mark.parametrize("fields", [{"success": True}, [1, 2]])
def test_fields_must_hold_exactly_the_scalar_fields(saved, tmp_path, fields):
    path = _rewrite(saved, tmp_path, _attr("fields", simio.dumps(fields)))
    _refused(path, f"attribute 'fields' must hold exactly {sorted(oio._SCALAR_FIELDS)}")


@pytest.mark.parametrize("name, value, what", [
    ("success", 1, "True or False"), ("message", 3, "a string"),
    ("propellant", "much", "a real number"), ("objective", True, "a real number"),
    ("violations", [], "a dict"), ("tolerances", 0.1, "a dict"),
    ("iterations", True, "an integer"), ("iterations", 7.0, "an integer"),
    ("solve_time", 1, "a real number"), ("method", None, "a string"),
    ("history", {}, "a list"), ("kkt", "x", "a dict"), ("extra", [], "a dict"),
    ("message", ["x" * 80], "a string")])
def test_each_scalar_field_type(saved, tmp_path, name, value, what):
    path = _rewrite(saved, tmp_path, _fields(**{name: value}))
    _refused(path, f"attribute 'fields': {name!r} = {value!r:.60} is not {what}")


@pytest.mark.parametrize("name", ["violations", "tolerances", "kkt"])
@pytest.mark.parametrize("value", [True, "1e-9", None])
def test_figures_must_be_real_numbers(saved, tmp_path, name, value):
    path = _rewrite(saved, tmp_path, _fields(**{name: {"ok": 1.0, "bad": value}}))
    _refused(path, f"attribute 'fields': {name}['bad'] = {value!r:.60} is not a real number")


def test_figure_keys_must_be_text(saved, tmp_path):
    path = _rewrite(saved, tmp_path, _fields(kkt={1: 1.0}))
    _refused(path, "attribute 'fields': kkt[1] = 1.0 is not a real number")


def test_figures_of_each_number_type_are_read(saved, tmp_path):
    figures = {"i": 1, "f": 1.5, "ni": np.int64(2), "nf": np.float64(0.25)}
    path = _rewrite(saved, tmp_path, _fields(violations=figures, tolerances=figures,
                                             kkt=figures))
    back = ReconfigurationSolution.load(path)
    assert back.violations == back.tolerances == back.kkt == figures


def test_history_must_be_records(saved, tmp_path):
    path = _rewrite(saved, tmp_path, _fields(history=[{"it": 1}, 2]))
    _refused(path, "attribute 'fields': 'history' is not a list of records (dicts)")


@pytest.mark.parametrize("problem", [{"duration": 1.0}, [1]])
def test_problem_must_hold_exactly_its_fields(saved, tmp_path, problem):
    path = _rewrite(saved, tmp_path, _attr("problem", simio.dumps(problem)))
    _refused(path, f"attribute 'problem' must hold exactly {sorted(oio._PROBLEM_FIELDS)}")


def _problem_fields(saved, **kw):
    ds = xr.open_dataset(saved, engine="h5netcdf")
    pf = simio.loads(ds.attrs["problem"])
    pf.update(kw)
    return simio.dumps(pf)


def test_stored_intervals_must_match(saved, tmp_path):
    path = _rewrite(saved, tmp_path, _attr("problem", _problem_fields(saved, intervals=5)))
    _refused(path, f"the stored problem has intervals = 5 but the solution {K}")


def test_stored_problem_must_be_valid(saved, tmp_path):
    path = _rewrite(saved, tmp_path, _attr("problem", _problem_fields(saved, duration=-1.0)))
    _refused(path, "the stored problem is not valid: duration = -1.0: must be > 0")


def test_a_mislabelled_axis_is_refused(saved, tmp_path):
    def edit(ds):
        return ds.assign_coords(axis=["y", "x", "z"])
    _refused(_rewrite(saved, tmp_path, edit),
             "coordinate 'axis' = ['y', 'x', 'z'] is not ['x', 'y', 'z'] (the arrays are read "
             "by position along it)")


# ------------------------------------------------------------------ long form
@pytest.mark.parametrize("with_problem", [True, False])
def test_dataframe_rows_by_hand(with_problem):
    s = _solution(problem=with_problem)
    df = oio.solution_to_dataframe(s)
    assert list(df.columns) == ["time", "satellite", "quantity", "axis", "value", "unit"]
    assert len(df) == (K + 1) * 6 * N + K * (3 * N + L)
    assert str(df["satellite"].dtype) == "Int64"
    rows = []
    for quantity, unit, arr, times, off in (("position", "m", s.hill, s.t, 0),
                                            ("velocity", "m/s", s.hill, s.t, 3),
                                            ("thrust", "m/s^2", s.thrust, s.t[:-1], 0)):
        for k, tk in enumerate(times):
            for i in range(N):
                for a, ax in enumerate("xyz"):
                    rows.append((tk, i, quantity, ax, arr[k, i, off + a], unit))
    names = ["0-1", "1-2"] if with_problem else ["0", "1"]
    for k, tk in enumerate(s.t[:-1]):
        for l in range(L):
            rows.append((tk, None, "alpha", names[l], s.alpha[k, l], "N"))
    got = [(r.time, None if r.satellite is pd_na() else int(r.satellite), r.quantity, r.axis,
            r.value, r.unit) for r in df.itertuples()]
    assert got == rows


def pd_na():
    import pandas as pd
    return pd.NA


def test_dataframe_without_links_has_no_alpha_rows():
    lone = mx.chain_equilibrium([100.0], [], ORB)
    p = ReconfigurationProblem(lone, lone, 3000.0, intervals=K)
    s = ReconfigurationSolution(**dict(SCALARS, status=SolveStatus.SOLVED,
                                       t=np.linspace(0, 3000.0, K + 1),
                                       hill=np.ones((K + 1, 1, 6)), alpha=np.zeros((K, 0)),
                                       thrust=np.ones((K, 1, 3)), delta_v=np.ones(1),
                                       problem=p))
    df = oio.solution_to_dataframe(s)
    assert len(df) == (K + 1) * 6 + K * 3
    assert "alpha" not in set(df["quantity"])


# ------------------------------------------------------------------ figures
@pytest.mark.parametrize("plane, h, v, xlabel, ylabel", [
    ("xy", 1, 0, "y, along-track (km)", "x, radial (m)"),
    ("xz", 2, 0, "z, orbit-normal (m)", "x, radial (m)"),
    ("yz", 1, 2, "y, along-track (km)", "z, orbit-normal (m)")])
def test_trajectory_plane_by_its_lines(sol, plane, h, v, xlabel, ylabel):
    fig = oio.plot_solution(sol, plane=plane)
    ax, = fig.axes
    f = {0: 1.0, 1: 1e-3, 2: 1.0}            # y spans km (4e3 scale), x and z metres
    lines = ax.get_lines()
    assert [ln.get_label() for ln in lines] == ["sat 1", "sat 2", "sat 3"]
    for i, ln in enumerate(lines):
        np.testing.assert_allclose(ln.get_xdata(), sol.hill[:, i, h] * f[h], rtol=1e-15)
        np.testing.assert_allclose(ln.get_ydata(), sol.hill[:, i, v] * f[v], rtol=1e-15)
        assert ln.get_linewidth() == 1.0
    marks = ax.collections
    assert len(marks) == 2 * N
    for i in range(N):
        for j, k in enumerate((0, -1)):
            c = marks[2 * i + j]
            np.testing.assert_allclose(c.get_offsets(),
                                       [[sol.hill[k, i, h] * f[h], sol.hill[k, i, v] * f[v]]])
            np.testing.assert_allclose(c.get_facecolor()[0][:3],
                                       matplotlib.colors.to_rgb(lines[i].get_color()))
            assert c.get_sizes().tolist() == [20.0] and c.get_zorder() == 3
    assert (ax.get_xlabel(), ax.get_ylabel()) == (xlabel, ylabel)
    assert ax.get_title() == "solved: objective 2.5 kg"
    assert ax.get_legend() is not None
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["sat 1", "sat 2", "sat 3"]
    plt.close(fig)


def test_start_and_end_markers_differ(sol):
    fig = oio.plot_solution(sol)
    ax = fig.axes[0]
    paths = [c.get_paths()[0].vertices.shape for c in ax.collections[:2]]
    circle = matplotlib.markers.MarkerStyle("o").get_path().vertices.shape
    cross = matplotlib.markers.MarkerStyle("x").get_path().vertices.shape
    assert paths == [circle, cross]
    plt.close(fig)


@pytest.mark.parametrize("plane", ["xx", 2, None])
def test_unknown_plane(sol, plane):
    with pytest.raises(InputError) as e:
        oio.plot_solution(sol, plane=plane)
    assert e.value.field == "plane"
    assert str(e.value) == f"plane = {plane!r}: must be one of ('xy', 'xz', 'yz')"


@pytest.mark.parametrize("time", ["orbits", "s"])
def test_alpha_steps_with_the_last_value_held(sol, time):
    fig = oio.plot_solution(sol, kind="alpha", time=time)
    ax, = fig.axes
    period = ORB.period
    tx = sol.t / period if time == "orbits" else sol.t
    lines = ax.get_lines()
    assert [ln.get_label() for ln in lines] == ["link 1-2", "link 2-3"]
    for l, ln in enumerate(lines):
        np.testing.assert_allclose(ln.get_xdata(), tx, rtol=1e-15)
        np.testing.assert_allclose(ln.get_ydata(),
                                   np.append(sol.alpha[:, l], sol.alpha[-1, l]) * 1e3,
                                   rtol=1e-15)          # mN: alpha < 0.02 N
        assert ln.get_drawstyle() == "steps-post" and ln.get_linewidth() == 0.9
    assert ax.get_ylabel() == "exchange force $\\alpha$ (mN)"
    assert ax.get_xlabel() == (f"time (orbits of {period:.0f} s)" if time == "orbits"
                               else "time (s)")
    plt.close(fig)


def test_without_a_problem_time_falls_back_to_seconds_and_links_by_index():
    s = _solution(problem=False)
    fig = oio.plot_solution(s, kind="alpha")
    ax, = fig.axes
    assert [ln.get_label() for ln in ax.get_lines()] == ["link 1", "link 2"]
    np.testing.assert_array_equal(ax.get_lines()[0].get_xdata(), s.t)
    assert ax.get_xlabel() == "time (s)"
    assert ax.get_title() == "solved: objective 2.5"
    plt.close(fig)
    with pytest.raises(InputError) as e:         # no period: orbits cannot be asked for
        oio.plot_solution(s, kind="thrust", time="days")
    assert e.value.field == "time"


def test_thrust_three_panels(sol):
    fig = oio.plot_solution(sol, kind="thrust", time="s", title="mine")
    axes = fig.axes
    assert len(axes) == 3
    for k, a in enumerate(axes):
        lines = a.get_lines()
        assert [ln.get_label() for ln in lines] == ["sat 1", "sat 2", "sat 3"]
        top = np.abs(sol.thrust[:, :, k]).max()
        f, p = (1e6, "µ") if top < 1e-3 else (1e3, "m")
        for i, ln in enumerate(lines):
            np.testing.assert_allclose(ln.get_xdata(), sol.t, rtol=1e-15)
            np.testing.assert_allclose(
                ln.get_ydata(), np.append(sol.thrust[:, i, k], sol.thrust[-1, i, k]) * f,
                rtol=1e-15)
            assert ln.get_drawstyle() == "steps-post" and ln.get_linewidth() == 0.9
        name = ("x, radial", "y, along-track", "z, orbit-normal")[k]
        assert a.get_ylabel() == f"{name}\nthrust ({p}m/s$^2$)"
    assert axes[-1].get_xlabel() == "time (s)"
    assert axes[0].get_title() == "mine" and axes[0].get_legend() is not None
    assert axes[1].get_legend() is None
    plt.close(fig)


def test_given_axes_are_drawn_on(sol):
    fig, ax = plt.subplots()
    assert oio.plot_solution(sol, kind="alpha", ax=ax) is fig
    assert len(ax.get_lines()) == L
    fig3, axes = plt.subplots(3, 1)
    assert oio.plot_solution(sol, kind="thrust", ax=axes) is fig3
    with pytest.raises(InputError) as e:
        oio.plot_solution(sol, kind="thrust", ax=ax)
    assert e.value.field == "ax"
    with pytest.raises(InputError) as e:
        oio.plot_solution(sol, kind="path")
    assert e.value.field == "kind"
    plt.close("all")


def test_no_legend_without_lines():
    lone = mx.chain_equilibrium([100.0], [], ORB)
    p = ReconfigurationProblem(lone, lone, 3000.0, intervals=K)
    s = ReconfigurationSolution(**dict(SCALARS, status=SolveStatus.SOLVED,
                                       t=np.linspace(0, 3000.0, K + 1),
                                       hill=np.ones((K + 1, 1, 6)), alpha=np.zeros((K, 0)),
                                       thrust=np.ones((K, 1, 3)), delta_v=np.ones(1),
                                       problem=p))
    fig = oio.plot_solution(s, kind="alpha")
    assert fig.axes[0].get_legend() is None and not fig.axes[0].get_lines()
    plt.close(fig)
