"""Result files: save/load bit for bit, xarray and pandas views, hostile files refused.

References, none of them the code under test:
* the in-memory result itself: every field is compared with the loaded one by its
  bytes, dtype, shape and Python type (``assert_same``), not by a tolerance;
* ``h5py`` reading the written file directly (what is on disk is float64/int64 with no
  fill value or packing);
* the arrays of the result indexed by hand for the xarray / pandas views.
"""

import dataclasses
import enum
import math
import os
import struct

import h5py
import numpy as np
import pytest
import xarray as xr

import momex_opt as mx
from momex_opt.exceptions import InputError
from momex_opt.mpc import MPCController
from momex_opt.mpc.log import MPCLog
from momex_opt.ocp import ReconfigurationProblem, ReconfigurationSolution, solve_reconfiguration
from momex_opt.sim import PDController, SimStatus, SimulationResult, simulate
from momex_opt.sim import io as simio

ORBIT = mx.Orbit(radius=6800e3)
#: Eq. (45): m = (1000, 100) kg, z* = (10, -100) m, y* = 10 m
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)


def pert(scale=1.0):
    """Eq. (46) offsets times ``scale``, shape (2, 6)."""
    p = np.zeros((2, 6))
    p[0, 1], p[0, 2], p[1, 0] = 0.01, 0.01, 0.01
    return p * scale


# ------------------------------------------------------------------ comparison
def assert_same(a, b, where="result"):
    """Equal bit for bit: arrays by dtype, shape and bytes; floats by their 8 bytes;
    containers element by element; every value of the same type."""
    assert type(a) is type(b), f"{where}: {type(a)} != {type(b)}"
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert a.tobytes() == b.tobytes(), where
    elif isinstance(a, np.generic):
        assert a.dtype == b.dtype and a.tobytes() == b.tobytes(), where
    elif isinstance(a, float):
        assert struct.pack("<d", a) == struct.pack("<d", b), f"{where}: {a!r} != {b!r}"
    elif isinstance(a, dict):
        assert list(a) == list(b), f"{where}: keys {list(a)} != {list(b)}"
        for k in a:
            assert_same(a[k], b[k], f"{where}[{k!r}]")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{k}]")
    elif isinstance(a, mx.Equilibrium):
        for name in ("masses", "positions", "links", "alpha"):
            assert_same(np.asarray(getattr(a, name)), np.asarray(getattr(b, name)),
                        f"{where}.{name}")
        assert_same(a.orbit.radius, b.orbit.radius, f"{where}.orbit.radius")
        assert_same(a.orbit.mu, b.orbit.mu, f"{where}.orbit.mu")
    elif dataclasses.is_dataclass(a):
        for f in dataclasses.fields(a):
            if f.compare or isinstance(a, SimulationResult):
                assert_same(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, enum.Enum):
        assert a is b, where
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def roundtrip(res, tmp_path, name="r.nc"):
    path = tmp_path / name
    res.save(path)
    return type(res).load(path)


# -------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def pd_j2():
    """PD J2 run with a propellant estimate (isp)."""
    return simulate(PAIR, orbits=1, controller=PDController(4.01 * PAIR.n ** 2, 0.5 * PAIR.n),
                    perturbation=pert(), j2=True, isp=220.0)


@pytest.fixture(scope="module")
def open_loop():
    """No controller, no J2, no isp (propellant None)."""
    return simulate(PAIR, orbits=0.5, perturbation=pert(), j2=False)


@pytest.fixture(scope="module")
def collision():
    """Satellite 2 flies at 1 m/s towards satellite 1 (110 m away along z): the run
    stops on the collision event."""
    p = np.zeros((2, 6))
    p[1, 5] = 1.0
    return simulate(PAIR, orbits=0.5, perturbation=p, j2=True)


@pytest.fixture(scope="module")
def mpc_runs():
    good = MPCController(PAIR, 60.0, horizon=10)
    res = simulate(PAIR, t_span=600.0, controller=good, perturbation=pert(), j2=True,
                   control_period=60.0)
    # an MPC whose QP is never solved: NaN objectives, the LQR fallback in the log
    bad = MPCController(PAIR, 60.0, horizon=10, solver_options={"max_iter": 1}, fallback="lqr")
    res_bad = simulate(PAIR, t_span=300.0, controller=bad, perturbation=pert(), j2=True,
                       control_period=60.0)
    return res, res_bad


@pytest.fixture(scope="module")
def solution():
    s = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], ORBIT)
    t = mx.chain_equilibrium_from_positions([1000.0, 100.0], [20.0, -200.0], ORBIT)
    dev = np.zeros((2, 6))
    dev[0, 0] = 1.0
    p = ReconfigurationProblem(s, t, ORBIT.period, intervals=20, min_distance=5.0,
                               initial_deviation=dev, alpha_max=0.03, isp=300.0)
    return solve_reconfiguration(p)


# ------------------------------------------------------------- round trips
def test_pd_j2_run_round_trips_bit_for_bit(pd_j2, tmp_path):
    assert pd_j2.success and pd_j2.propellant is not None
    back = roundtrip(pd_j2, tmp_path)
    assert_same(pd_j2, back)
    assert back.status is SimStatus.COMPLETED
    # the gains the run knew, in the settings, exactly: 4.01 n^2 and 0.5 n
    assert back.settings["kp"] == [4.01 * PAIR.n ** 2] * 2
    assert back.settings["kd"] == [0.5 * PAIR.n] * 2


def test_open_loop_run_round_trips(open_loop, tmp_path):
    assert open_loop.propellant is None and open_loop.settings["j2"] is False
    back = roundtrip(open_loop, tmp_path)
    assert_same(open_loop, back)
    assert back.propellant is None


def test_run_stopped_by_a_collision_round_trips(collision, tmp_path):
    assert collision.status is SimStatus.COLLISION and not collision.success
    # the event time: 110 m closed at 1 m/s (to first order; gravity gradient is small)
    assert collision.t_events["collision"][0] == pytest.approx(110.0 - 0.1, rel=1e-2)
    back = roundtrip(collision, tmp_path)
    assert_same(collision, back)
    assert back.status is SimStatus.COLLISION
    assert_same(collision.t_events, back.t_events)


def test_mpc_run_round_trips_with_its_log(mpc_runs, tmp_path):
    res, res_bad = mpc_runs
    for k, r in enumerate((res, res_bad)):
        log = r.controller_logs["mpc"]
        assert isinstance(log, MPCLog) and len(log) == int(r.t[-1] // 60.0)
        back = roundtrip(r, tmp_path, f"mpc{k}.nc")
        assert isinstance(back.controller_logs["mpc"], MPCLog)
        assert_same(r, back)
    # the failed run's NaN objectives came back as NaN, the statuses as strings
    log = back.controller_logs["mpc"]
    assert all(math.isnan(v) for v in log.objective)
    assert log.status == ["max_iter"] * 5 and log.action == ["lqr"] * 5


def test_nan_inf_signed_zero_and_exact_settings_are_kept(pd_j2, tmp_path):
    hill = pd_j2.hill.copy()
    hill[3, 1, 4] = np.nan
    hill[4, 0, 0] = -0.0
    alpha = pd_j2.alpha.copy()
    alpha[2, 0] = np.inf
    settings = {**pd_j2.settings, "tiny": 5e-324, "third": 1.0 / 3.0, "neg": -np.inf,
                "tuple": (1, 2.5), "keys": {3: "three"}, "np": np.float32(0.1)}
    res = dataclasses.replace(pd_j2, hill=hill, alpha=alpha, settings=settings)
    back = roundtrip(res, tmp_path)
    assert_same(res, back)
    assert np.isnan(back.hill[3, 1, 4]) and math.copysign(1.0, back.hill[4, 0, 0]) == -1.0
    assert back.settings["keys"] == {3: "three"} and type(back.settings["np"]) is np.float32


def test_file_holds_plain_float64_arrays(pd_j2, tmp_path):
    # read with h5py, not xarray: no fill value, no packing, the values as they are
    path = tmp_path / "r.nc"
    pd_j2.save(path)
    with h5py.File(path, "r") as f:
        assert f["hill"].dtype == np.float64 and "_FillValue" not in f["hill"].attrs
        assert f["hill"][()].tobytes() == pd_j2.hill.tobytes()
        assert f["equilibrium_links"].dtype == np.int64
        assert f.attrs["momex_opt_format"] == "momex_opt.SimulationResult"


def test_reconfiguration_solution_round_trips(solution, tmp_path):
    assert solution.success and solution.problem.alpha_max is not None
    back = roundtrip(solution, tmp_path)
    assert_same(solution, back, "solution")
    # the problem, rebuilt: its equilibria and every field
    for name in ("start", "target"):
        assert_same(getattr(solution.problem, name), getattr(back.problem, name), name)
    for name in ("duration", "intervals", "initial_deviation", "alpha_max", "isp",
                 "min_distance", "thrust_norm", "objective", "dynamics"):
        assert_same(getattr(solution.problem, name), getattr(back.problem, name), name)
    assert_same(solution.history, back.history, "history")
    assert back.problem.objective_unit() == "kg"


# ------------------------------------------------------------- overwrite
def test_saving_twice_refuses_and_overwrite_replaces(pd_j2, open_loop, tmp_path):
    path = tmp_path / "r.nc"
    pd_j2.save(path)
    with pytest.raises(InputError, match="exists: results are written to new files only"):
        open_loop.save(path)
    assert_same(pd_j2, SimulationResult.load(path))      # untouched
    open_loop.save(path, overwrite=True)
    assert_same(open_loop, SimulationResult.load(path))
    assert sorted(os.listdir(tmp_path)) == ["r.nc"]      # no temporary file left behind


def test_saving_into_a_folder_or_a_missing_folder_is_refused(pd_j2, tmp_path):
    with pytest.raises(InputError, match="is a folder"):
        pd_j2.save(tmp_path)
    with pytest.raises(InputError, match="does not exist"):
        pd_j2.save(tmp_path / "no" / "r.nc")


def test_unregistered_log_is_refused_not_dropped(pd_j2, tmp_path):
    class MyLog:
        pass

    res = dataclasses.replace(pd_j2, controller_logs={"mine": MyLog()})
    with pytest.raises(InputError, match=r"controller_logs\['mine'\] is a .*MyLog.*no file "
                                         r"form"):
        res.save(tmp_path / "r.nc")
    assert os.listdir(tmp_path) == []
    # the in-memory view lists it instead
    ds = res.to_xarray()
    assert ds.attrs["controller_logs_not_stored"] == '["mine"]'


# ------------------------------------------------------------ hostile files
@pytest.fixture
def good_file(pd_j2, tmp_path):
    path = tmp_path / "good.nc"
    pd_j2.save(path)
    return path


def _rewrite(good_file, tmp_path, edit, name="bad.nc"):
    ds = xr.open_dataset(good_file, engine="h5netcdf", mask_and_scale=False).load()
    ds = edit(ds)
    path = tmp_path / name
    ds.to_netcdf(path, engine="h5netcdf")
    return path


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        SimulationResult.load(tmp_path / "absent.nc")


def test_text_file_is_refused(tmp_path):
    path = tmp_path / "notes.nc"
    path.write_text("hello\n")
    with pytest.raises(InputError, match=f"{path}: not a readable NetCDF-4/HDF5 file"):
        SimulationResult.load(path)


def test_truncated_file_is_refused(good_file, tmp_path):
    data = good_file.read_bytes()
    path = tmp_path / "half.nc"
    path.write_bytes(data[:len(data) // 2])
    with pytest.raises(InputError, match="half.nc: not a readable .* corrupt or truncated"):
        SimulationResult.load(path)


def test_foreign_netcdf_is_not_a_result(tmp_path):
    path = tmp_path / "other.nc"
    xr.Dataset({"a": ("x", np.arange(3.0))}).to_netcdf(path, engine="h5netcdf")
    with pytest.raises(InputError, match="other.nc: not a momex_opt result file"):
        SimulationResult.load(path)


def test_other_kind_of_result_is_refused(solution, tmp_path):
    path = tmp_path / "sol.nc"
    solution.save(path)
    with pytest.raises(InputError, match="holds a 'momex_opt.ReconfigurationSolution', not "
                                         "a 'momex_opt.SimulationResult'"):
        SimulationResult.load(path)


def test_newer_format_version_is_refused(good_file, tmp_path):
    def edit(ds):
        ds.attrs["momex_opt_format_version"] = simio.SIM_VERSION + 1
        return ds
    with pytest.raises(InputError, match="version 2 is newer .* upgrade momex_opt"):
        SimulationResult.load(_rewrite(good_file, tmp_path, edit))


def test_missing_variable_is_refused(good_file, tmp_path):
    with pytest.raises(InputError, match="bad.nc: variable 'thrust' is missing"):
        SimulationResult.load(_rewrite(good_file, tmp_path, lambda ds: ds.drop_vars("thrust")))


def test_mistyped_variable_is_refused(good_file, tmp_path):
    def edit(ds):
        ds["hill"] = ds["hill"].astype(np.float32)
        return ds
    with pytest.raises(InputError, match="variable 'hill' has dtype float32, expected float64"):
        SimulationResult.load(_rewrite(good_file, tmp_path, edit))


def test_variable_with_wrong_dims_is_refused(good_file, tmp_path):
    def edit(ds):
        ds["delta_v"] = ("link", np.zeros(ds.sizes["link"]))
        return ds
    with pytest.raises(InputError, match=r"variable 'delta_v' has dimensions \('link',\)"):
        SimulationResult.load(_rewrite(good_file, tmp_path, edit))


def test_corrupt_json_attribute_is_refused(good_file, tmp_path):
    def edit(ds):
        ds.attrs["settings"] = '{"j2": tru'
        return ds
    with pytest.raises(InputError, match="attribute 'settings' is not valid typed JSON"):
        SimulationResult.load(_rewrite(good_file, tmp_path, edit))


def test_mistyped_attribute_and_unknown_status_are_refused(good_file, tmp_path):
    def nfev(ds):
        ds.attrs["nfev"] = "many"
        return ds

    def status(ds):
        ds.attrs["status"] = "exploded"
        return ds
    with pytest.raises(InputError, match="attribute 'nfev' = 'many' is not an integer"):
        SimulationResult.load(_rewrite(good_file, tmp_path, nfev, "a.nc"))
    with pytest.raises(InputError, match="status 'exploded' is not one of"):
        SimulationResult.load(_rewrite(good_file, tmp_path, status, "b.nc"))


def test_stored_equilibrium_that_breaks_eq3_is_refused(good_file, tmp_path):
    def edit(ds):
        ds["equilibrium_alpha"] = ds["equilibrium_alpha"] * 2.0
        return ds
    with pytest.raises(InputError, match="the stored equilibrium is not a valid equilibrium"):
        SimulationResult.load(_rewrite(good_file, tmp_path, edit))


def test_unknown_log_type_in_a_file_is_refused(good_file, tmp_path):
    def edit(ds):
        ds.attrs["controller_logs"] = '{"x": {"__log__": "Nope", "fields": {}}}'
        return ds
    with pytest.raises(InputError, match="controller log type 'Nope' is not registered"):
        SimulationResult.load(_rewrite(good_file, tmp_path, edit))


def test_solution_file_with_missing_problem_field_is_refused(solution, tmp_path):
    path = tmp_path / "sol.nc"
    solution.save(path)

    def edit(ds):
        ds.attrs["problem"] = simio.dumps({"duration": 1.0})
        return ds
    with pytest.raises(InputError, match="attribute 'problem' must hold exactly"):
        ReconfigurationSolution.load(_rewrite(path, tmp_path, edit))


# ------------------------------------------------------------ xarray / pandas
def test_to_xarray_dims_values_and_units(pd_j2):
    ds = pd_j2.to_xarray()
    T = pd_j2.t.size
    assert ds["hill"].dims == ("time", "satellite", "state")
    assert dict(ds.sizes) == {"time": T, "satellite": 2, "state": 6, "link": 1, "axis": 3,
                              "eci_state": 6, "end": 2}
    assert list(ds["state"].values) == ["x", "y", "z", "vx", "vy", "vz"]
    assert list(ds["state_units"].values) == ["m", "m", "m", "m/s", "m/s", "m/s"]
    assert ds["time"].attrs["units"] == "s" and ds["alpha"].attrs["units"] == "N"
    assert ds["thrust"].attrs["units"] == "m/s^2" and ds["propellant"].attrs["units"] == "kg"
    # elements indexed by label against the arrays indexed by position
    k = T // 3
    assert ds["hill"].sel(time=pd_j2.t[k], satellite=1, state="vz").item() == \
        pd_j2.hill[k, 1, 5]
    assert ds["thrust"].sel(satellite=0, axis="y").values[k] == pd_j2.thrust[k, 0, 1]
    assert ds["alpha"].isel(time=-1, link=0).item() == pd_j2.alpha[-1, 0]
    assert ds["delta_v_history"].isel(time=k, satellite=1).item() == \
        pd_j2.delta_v_history[k, 1]
    assert ds["reference"].sel(eci_state="VY").values[k] == pd_j2.reference[k, 4]
    assert ds.attrs["status"] == "completed" and ds.attrs["nfev"] == pd_j2.nfev
    assert ds.attrs["equilibrium_orbit_radius"] == 6800e3
    assert "numpy" in ds.attrs["versions"]


def test_to_dataframe_rows_and_lookups(pd_j2):
    df = pd_j2.to_dataframe()
    T, N, L = pd_j2.t.size, 2, 1
    # position, velocity, thrust (3 axes each), delta-v per satellite; alpha per link
    assert len(df) == T * N * 3 + T * N * 3 + T * N * 3 + T * N + T * L
    assert list(df.columns) == ["time", "satellite", "quantity", "axis", "value", "unit"]
    k = 7
    row = df[(df.time == pd_j2.t[k]) & (df.satellite == 1) & (df.quantity == "thrust")
             & (df.axis == "x")]
    assert len(row) == 1 and row.value.item() == pd_j2.thrust[k, 1, 0]
    assert row.unit.item() == "m/s^2"
    row = df[(df.time == pd_j2.t[k]) & (df.quantity == "velocity") & (df.satellite == 0)
             & (df.axis == "z")]
    assert row.value.item() == pd_j2.hill[k, 0, 5]
    row = df[(df.time == pd_j2.t[-1]) & (df.quantity == "alpha")]
    assert row.value.item() == pd_j2.alpha[-1, 0] and row.axis.item() == "0-1"
    assert row.satellite.isna().all()


def test_solution_views(solution):
    ds = solution.to_xarray()
    K = solution.alpha.shape[0]
    assert ds["hill"].dims == ("node", "satellite", "state") and ds.sizes["node"] == K + 1
    assert ds["thrust"].sel(interval=3, satellite=1, axis="x").item() == \
        solution.thrust[3, 1, 0]
    df = solution.to_dataframe()
    assert len(df) == (K + 1) * 2 * 6 + K * (2 * 3 + 1)
    row = df[(df.quantity == "alpha") & (df.time == solution.t[5])]
    assert row.value.item() == solution.alpha[5, 0]


# ------------------------------------------------------------ edge shapes
def test_single_satellite_without_links_round_trips(tmp_path):
    one = mx.solve_equilibrium([100.0], [[0.0, 0.0, 0.0]], [], ORBIT)
    res = simulate(one, orbits=0.1, controller=PDController(1e-6))
    assert res.alpha.shape == (res.t.size, 0)
    back = roundtrip(res, tmp_path)
    assert_same(res, back)
    assert back.equilibrium.links.shape == (0, 2)
    assert len(res.to_dataframe()) == res.t.size * 10


def test_solution_without_problem_round_trips(solution, tmp_path):
    bare = dataclasses.replace(solution, problem=None)
    back = roundtrip(bare, tmp_path)
    assert back.problem is None
    assert_same(bare, back, "solution")


def test_a_folder_is_not_a_result_file(tmp_path):
    with pytest.raises(InputError, match="not a regular file"):
        SimulationResult.load(tmp_path)
