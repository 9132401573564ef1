"""Red-team attacks on the result files, plots and reprs (momex_opt.sim.io,
momex_opt.ocp.io, momex_opt.sim.plotting).

Each test states the correct behaviour: a hostile or odd file is refused with
InputError naming the file; save never leaves a partial file, never writes what load
refuses, and refuses odd paths clearly; plots and reprs work on edge results.
References: h5py/xarray writing the hostile files by hand, the in-memory result.
"""

import dataclasses
import os
import shutil
import signal
import subprocess
import sys
import textwrap

import h5py
import numpy as np
import pytest
import xarray as xr

import momex_opt as mx
from momex_opt.exceptions import InputError
from momex_opt.ocp import ReconfigurationProblem, ReconfigurationSolution, solve_reconfiguration
from momex_opt.sim import PDController, SimulationResult, simulate
from momex_opt.sim import io as simio

from test_result_io import assert_same

ORBIT = mx.Orbit(radius=6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)
PY = sys.executable


def pert():
    p = np.zeros((2, 6))
    p[0, 1], p[0, 2], p[1, 0] = 0.01, 0.01, 0.01
    return p


@pytest.fixture(scope="module")
def run():
    return simulate(PAIR, orbits=0.05, controller=PDController(4.01 * PAIR.n ** 2, 0.5 * PAIR.n),
                    perturbation=pert(), j2=True, isp=220.0)


@pytest.fixture(scope="module")
def solution():
    s = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], ORBIT)
    t = mx.chain_equilibrium_from_positions([1000.0, 100.0], [20.0, -200.0], ORBIT)
    return solve_reconfiguration(ReconfigurationProblem(s, t, ORBIT.period, intervals=8,
                                                        min_distance=5.0))


@pytest.fixture
def good(run, tmp_path):
    return run.save(tmp_path / "good.nc")


def rewrite(src, tmp_path, edit, name="bad.nc"):
    ds = xr.open_dataset(src, engine="h5netcdf", mask_and_scale=False).load()
    path = tmp_path / name
    edit(ds).to_netcdf(path, engine="h5netcdf")
    return path


def set_attr(name, value):
    def edit(ds):
        ds.attrs[name] = value
        return ds
    return edit


def refused(path, match, cls=SimulationResult):
    with pytest.raises(InputError, match=match) as e:
        cls.load(path)
    assert str(path) in str(e.value)


# ================================================================ file structure
def test_dataset_with_external_storage_is_refused(good, tmp_path):
    # an HDF5 dataset whose bytes live in another file: load must not read that file
    secret = tmp_path / "secret.bin"
    np.array([7.0, 8.0]).tofile(secret)
    path = tmp_path / "ext.nc"
    shutil.copy(good, path)
    with h5py.File(path, "a") as f:
        attrs = {k: v for k, v in f["delta_v"].attrs.items() if k != "DIMENSION_LIST"}
        del f["delta_v"]
        d = f.create_dataset("delta_v", shape=(2,), dtype="<f8",
                             external=[(str(secret), 0, 16)])
        d.attrs.update(attrs)
        d.dims[0].attach_scale(f["satellite"])
    refused(path, "external storage")


def test_external_link_is_refused(good, tmp_path):
    other = tmp_path / "other.h5"
    with h5py.File(other, "w") as f:
        f["dv"] = np.array([7.0, 8.0])
    path = tmp_path / "elink.nc"
    shutil.copy(good, path)
    with h5py.File(path, "a") as f:
        del f["delta_v"]
        f["delta_v"] = h5py.ExternalLink(str(other), "/dv")
    refused(path, "'delta_v' is an external link")


def test_extra_group_is_refused(good, tmp_path):
    path = tmp_path / "grp.nc"
    shutil.copy(good, path)
    with h5py.File(path, "a") as f:
        f.create_group("extra")["x"] = np.arange(3.0)
    refused(path, "group 'extra'")


def test_huge_declared_size_is_refused_before_allocating(good, tmp_path):
    # a 24 kB file declaring 8 GB of (unwritten, chunked) data; run under a 3 GB address
    # space limit so the attack cannot hurt the machine
    path = tmp_path / "big.nc"
    shutil.copy(good, path)
    with h5py.File(path, "a") as f:
        f.create_dataset("junk", shape=(10 ** 9,), dtype="<f8", chunks=(10 ** 6,))
    code = textwrap.dedent(f"""
        import resource
        from momex_opt.sim import SimulationResult
        from momex_opt.exceptions import InputError
        resource.setrlimit(resource.RLIMIT_AS, (3 * 2**30, 3 * 2**30))
        try:
            SimulationResult.load({str(path)!r})
        except InputError as e:
            print("REFUSED", e)
    """)
    out = subprocess.run([PY, "-c", code], capture_output=True, text=True, timeout=120)
    assert "REFUSED" in out.stdout, out.stderr
    assert "declares" in out.stdout and "MemoryError" not in out.stdout, out.stdout


def test_fifo_swapped_in_after_the_check_does_not_hang(tmp_path):
    # the path is a regular file when checked and a FIFO when opened (simulated by
    # making the checks lie): load must refuse, not block forever on open()
    fifo = tmp_path / "fifo.nc"
    os.mkfifo(fifo)
    code = textwrap.dedent(f"""
        import pathlib
        pathlib.Path.is_file = lambda self: True
        pathlib.Path.exists = lambda self: True
        from momex_opt.sim import SimulationResult
        from momex_opt.exceptions import InputError
        try:
            SimulationResult.load({str(fifo)!r})
        except InputError as e:
            print("REFUSED", e)
    """)
    try:
        out = subprocess.run([PY, "-c", code], capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        pytest.fail("load blocked on a FIFO")
    assert "REFUSED" in out.stdout and "not a regular file" in out.stdout, out.stderr


def test_format_attribute_that_is_an_array_is_refused(good, tmp_path):  # pins
    path = tmp_path / "fmt.nc"
    shutil.copy(good, path)
    with h5py.File(path, "a") as f:
        f.attrs["momex_opt_format"] = np.array([b"momex_opt.SimulationResult", b"x"])
    refused(path, "not a momex_opt result|holds")


def test_symlink_to_a_result_loads(run, good, tmp_path):       # pins behaviour
    link = tmp_path / "link.nc"
    os.symlink(good, link)
    assert_same(run, SimulationResult.load(link))


def test_missing_file_and_folder_still_refused(tmp_path):       # pins behaviour
    refused(tmp_path / "absent.nc", "no such file")
    with pytest.raises(InputError, match="not a regular file"):
        SimulationResult.load(tmp_path)


# ================================================================ typed JSON
def test_deeply_nested_json_is_refused_not_recursion_error(good, tmp_path):
    with pytest.raises(ValueError):
        simio.loads("[" * 100000 + "]" * 100000)
    deep = '{"a": ' + "[" * 100000 + "]" * 100000 + "}"
    refused(rewrite(good, tmp_path, set_attr("settings", deep)), "settings")


@pytest.mark.parametrize("shape", ["[-1]", '"2"', "[1.9]", "[true]", "[2, -1]"])
def test_ndarray_tag_with_a_bad_shape_is_refused(shape):
    text = '{"__ndarray__": "<f8", "shape": %s, "b64": "AAAAAAAAAAAAAAAAAAAAAA=="}' % shape
    with pytest.raises(ValueError):
        simio.loads(text)


def test_base64_with_garbage_characters_is_refused():
    # 16 valid characters plus junk: b64decode(validate=False) would silently skip it
    text = '{"__ndarray__": "<f8", "shape": [2], "b64": "AAAA!!AAAA**AAAA$$AAAA%%AAAAAAAA"}'
    with pytest.raises(ValueError):
        simio.loads(text)


def test_tag_with_unknown_extra_keys_is_refused():
    with pytest.raises(ValueError):
        simio.loads('{"__tuple__": [1], "junk": 2}')


@pytest.mark.parametrize("dt", ["|O", "<U3", "|V8", "<M8[s]", "<c16", "(2,)<f8", "f8,f8"])
def test_non_numeric_dtype_tags_are_refused(dt):                # pins behaviour
    with pytest.raises(ValueError):
        simio.loads('{"__ndarray__": "%s", "shape": [1], "b64": "AAAAAAAAAAAAAAAAAAAAAA=="}'
                    % dt)
    with pytest.raises(ValueError):
        simio.loads('{"__npscalar__": "%s", "b64": "AAAAAAAAAAAAAAAAAAAAAA=="}' % dt)


def test_huge_shape_in_json_is_refused_without_allocating():   # pins behaviour
    for shape in ("[100000000000000000000000000000]", "[4294967296, 4294967296]"):
        with pytest.raises(ValueError):
            simio.loads('{"__ndarray__": "<f8", "shape": %s, "b64": ""}' % shape)


def test_exotic_settings_round_trip(run, tmp_path):
    settings = {**run.settings, "b": np.bool_(True), "i32": np.int32(-7),
                "zero_d": np.array(2.5), "fortran": np.asfortranarray(np.arange(6.0).reshape(2, 3)),
                "empty": np.zeros((0, 3)), "big": 2 ** 100, "negzero": -0.0,
                "nested": {(1, "a"): [None, (np.float16(0.1),)]}, "__dunder": 1,
                "tagged": {"__ndarray__": "x"}, "u8": np.arange(3, dtype=np.uint8),
                "be": np.arange(3.0).astype(">f8")}
    res = dataclasses.replace(run, settings=settings)
    back = SimulationResult.load(res.save(tmp_path / "r.nc"))
    assert_same(res, back)


# ================================================================ decoded types
def test_t_events_that_are_not_arrays_are_refused(good, tmp_path):
    refused(rewrite(good, tmp_path, set_attr("t_events", '{"collision": "boom"}')),
            "t_events")


def test_controller_log_that_is_not_a_log_is_refused(good, tmp_path):
    refused(rewrite(good, tmp_path, set_attr("controller_logs", '{"mpc": {"a": 1}}')),
            "controller_logs")


def test_mpc_log_with_mistyped_fields_is_refused(good, tmp_path):
    text = '{"mpc": {"__log__": "MPCLog", "fields": {"t": "abc"}}}'
    refused(rewrite(good, tmp_path, set_attr("controller_logs", text)), "controller_logs")


def test_file_without_time_samples_is_refused(good, tmp_path):
    refused(rewrite(good, tmp_path, lambda ds: ds.isel(time=slice(0, 0))), "time")


def test_negative_nfev_is_refused(good, tmp_path):
    refused(rewrite(good, tmp_path, set_attr("nfev", -5)), "nfev")


def test_bad_link_indices_are_refused(good, tmp_path):          # pins behaviour
    def links(ds):
        ds["equilibrium_links"] = (("link", "end"), np.array([[0, 5]], dtype=np.int64))
        return ds
    refused(rewrite(good, tmp_path, links), "not a valid equilibrium")


# ================================================================ solution files
@pytest.fixture
def sol_file(solution, tmp_path):
    return solution.save(tmp_path / "sol.nc")


def edit_json(attr, **kw):
    def edit(ds):
        f = simio.loads(ds.attrs[attr])
        f.update(kw)
        ds.attrs[attr] = simio.dumps(f)
        return ds
    return edit


@pytest.mark.parametrize("kw", [{"objective": "big"}, {"success": "yes"},
                                {"iterations": [1]}, {"iterations": True}, {"history": {}}, {"message": 3},
                                {"violations": [1.0]}])
def test_solution_fields_of_the_wrong_type_are_refused(sol_file, tmp_path, kw):
    refused(rewrite(sol_file, tmp_path, edit_json("fields", **kw)), list(kw)[0],
            ReconfigurationSolution)


def test_solution_problem_with_other_interval_count_is_refused(sol_file, tmp_path):
    refused(rewrite(sol_file, tmp_path, edit_json("problem", intervals=20)), "intervals",
            ReconfigurationSolution)


def test_solution_problem_field_types_are_checked(sol_file, tmp_path):   # pins behaviour
    refused(rewrite(sol_file, tmp_path, edit_json("problem", duration="x")),
            "not valid", ReconfigurationSolution)


# ================================================================ save
@pytest.mark.parametrize("field", ["message", "solver"])
def test_string_with_nul_is_refused_before_writing(run, tmp_path, field):
    res = dataclasses.replace(run, **{field: "abc\x00def"})
    with pytest.raises(InputError, match=field):
        res.save(tmp_path / "r.nc")
    assert os.listdir(tmp_path) == []


def test_string_with_lone_surrogate_is_refused(run, tmp_path):
    with pytest.raises(InputError, match="message"):
        dataclasses.replace(run, message="bad \udcff").save(tmp_path / "r.nc")
    assert os.listdir(tmp_path) == []


def test_nfev_beyond_int64_is_refused(run, tmp_path):
    with pytest.raises(InputError, match="nfev"):
        dataclasses.replace(run, nfev=2 ** 70).save(tmp_path / "r.nc")


def test_non_float64_arrays_are_refused_at_save(run, tmp_path):
    # a file load would refuse must not be written
    for name, value in (("alpha", run.alpha.astype(np.float32)),
                        ("hill", run.hill.astype(">f8"))):
        with pytest.raises(InputError, match=name):
            dataclasses.replace(run, **{name: value}).save(tmp_path / f"{name}.nc")
    assert os.listdir(tmp_path) == []


def test_longest_valid_file_name_can_be_saved(run, tmp_path):
    path = tmp_path / ("a" * 252 + ".nc")            # 255 bytes: a valid name
    assert_same(run, SimulationResult.load(run.save(path)))
    assert os.listdir(tmp_path) == [path.name]


def test_path_with_nul_is_refused(run, tmp_path):
    with pytest.raises(InputError, match="path"):
        run.save(str(tmp_path / "a\x00b.nc"))


def test_overwrite_refuses_to_replace_a_fifo(run, tmp_path):
    fifo = tmp_path / "fifo.nc"
    os.mkfifo(fifo)
    with pytest.raises(InputError, match="not a regular file"):
        run.save(fifo, overwrite=True)
    assert not fifo.is_file() and fifo.exists()


def test_dangling_symlink_is_refused_clearly(run, tmp_path):
    link = tmp_path / "dangling.nc"
    os.symlink(tmp_path / "nowhere.nc", link)
    with pytest.raises(InputError, match="symbolic link"):
        run.save(link)
    assert os.listdir(tmp_path) == ["dangling.nc"]


def test_symlink_to_a_user_file_is_never_written_through(run, tmp_path):   # pins
    user = tmp_path / "user.txt"
    user.write_text("precious")
    link = tmp_path / "link.nc"
    os.symlink(user, link)
    with pytest.raises(InputError, match="exists"):
        run.save(link)
    run.save(link, overwrite=True)          # replaces the link, not the user's file
    assert user.read_text() == "precious" and not link.is_symlink()


def test_write_failure_leaves_nothing_behind(run, tmp_path, monkeypatch):   # pins
    def boom(self, path, **kw):
        with open(path, "wb") as f:
            f.write(b"\x89HDF partial")
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(xr.Dataset, "to_netcdf", boom)
    with pytest.raises(OSError, match="No space left"):
        run.save(tmp_path / "r.nc")
    assert os.listdir(tmp_path) == []


def test_kill_mid_write_leaves_no_file_at_the_path(tmp_path):   # pins behaviour
    path = tmp_path / "r.nc"
    code = textwrap.dedent(f"""
        import time, xarray as xr, momex_opt as mx
        from momex_opt.sim import simulate
        real = xr.Dataset.to_netcdf
        def slow(self, p, **kw):
            real(self, p, **kw)
            print("WRITTEN", flush=True)
            time.sleep(60)
        xr.Dataset.to_netcdf = slow
        P = mx.chain_equilibrium([1000.0, 100.0], [110.0], mx.Orbit(radius=6800e3), y=10.0)
        simulate(P, orbits=0.02).save({str(path)!r})
    """)
    proc = subprocess.Popen([PY, "-c", code], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "WRITTEN"
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert not path.exists()            # only a hidden .tmp may remain
    assert all(n.startswith(".r.nc.") and n.endswith(".tmp") for n in os.listdir(tmp_path))


# ================================================================ plots
def one_sample(run):
    return dataclasses.replace(run, t=run.t[:1], hill=run.hill[:1], alpha=run.alpha[:1],
                               thrust=run.thrust[:1], delta_v_history=run.delta_v_history[:1],
                               reference=run.reference[:1])


@pytest.mark.parametrize("kind", ["deviation", "alpha", "thrust", "delta_v"])
def test_plots_of_edge_results(run, kind):                      # pins behaviour
    import matplotlib.pyplot as plt
    for res in (one_sample(run), dataclasses.replace(run, alpha=run.alpha * np.nan)):
        fig = res.plot(kind)
        plt.close(fig)


@pytest.mark.parametrize("settings", [{"kp": "high"}, {"inclination": "x"}, {"kp": []},
                                      {"kd": [1.0, "a"]}])
def test_plot_of_a_run_with_odd_settings_still_draws(run, settings):
    import matplotlib.pyplot as plt
    fig = dataclasses.replace(run, settings=settings).plot()
    plt.close(fig)


def test_plot_kind_that_is_an_array_is_refused(run, solution):
    with pytest.raises(InputError, match="kind"):
        run.plot(np.array(["alpha", "thrust"]))
    with pytest.raises(InputError, match="time"):
        run.plot(time=np.array(["s", "orbits"]))
    with pytest.raises(InputError, match="plane"):
        solution.plot(plane=np.array(["xy", "xz"]))


def test_plot_refuses_bad_ax(run):                              # pins behaviour
    import matplotlib.pyplot as plt
    fig, axs = plt.subplots(3)
    for kind, ax in (("deviation", fig), ("alpha", axs), ("deviation", axs[:2]),
                     ("alpha", "x")):
        with pytest.raises(InputError, match="ax"):
            run.plot(kind, ax=ax)
    plt.close(fig)


# ================================================================ repr
def test_repr_stays_short_on_edge_results(run, solution):      # pins behaviour
    for obj in (dataclasses.replace(run, message="x" * 10 ** 5), one_sample(run),
                dataclasses.replace(solution, message="x" * 10 ** 5)):
        text = repr(obj)
        assert len(text) < 200 and "\n" not in text and "array" not in text


# ================================================================ labels and consistency
@pytest.mark.parametrize("dim, order", [("state", [3, 4, 5, 0, 1, 2]), ("axis", [1, 0, 2]),
                                        ("eci_state", [1, 0, 2, 3, 4, 5])])
def test_reordered_labelled_dimension_is_refused(good, tmp_path, dim, order):
    # a user's ds.isel(state=[...]) written back: load reads by position, so velocities
    # would come back as positions
    refused(rewrite(good, tmp_path, lambda ds: ds.isel({dim: order})), dim)


def test_success_flag_contradicting_the_status_is_refused(good, tmp_path):
    refused(rewrite(good, tmp_path, set_attr("status", "collision")), "success")


def test_solution_without_intervals_is_refused(solution, tmp_path):
    bare = dataclasses.replace(solution, problem=None)
    path = bare.save(tmp_path / "sol.nc")
    refused(rewrite(path, tmp_path, lambda ds: ds.isel(node=slice(0, 1),
                                                       interval=slice(0, 0))),
            "interval", ReconfigurationSolution)


@pytest.mark.parametrize("settings", ['{"j2": "no"}', '{"j2": 1}', '{"inclination": "x"}',
                                      '{"raan": [1.0]}'])
def test_model_settings_of_the_wrong_type_are_refused(good, tmp_path, settings):
    # settings["j2"] decides the J2 model of res.eci: a string "no" would mean J2 on
    refused(rewrite(good, tmp_path, set_attr("settings", settings)), "settings")


def test_two_concurrent_saves_to_one_path_one_wins(run, tmp_path):   # pins behaviour
    path = tmp_path / "r.nc"
    code = textwrap.dedent(f"""
        import sys, momex_opt as mx
        from momex_opt.sim import simulate
        from momex_opt.exceptions import InputError
        P = mx.chain_equilibrium([1000.0, 100.0], [110.0], mx.Orbit(radius=6800e3), y=10.0)
        r = simulate(P, orbits=0.02 * (1 + int(sys.argv[1])))
        import time; time.sleep(max(0.0, float(sys.argv[2]) - time.time()))
        try:
            r.save({str(path)!r}); print("SAVED", r.t.size)
        except InputError as e:
            print("REFUSED")
    """)
    import time
    go = str(time.time() + 8.0)
    procs = [subprocess.Popen([PY, "-c", code, str(k), go], stdout=subprocess.PIPE, text=True)
             for k in range(2)]
    outs = [p.communicate(timeout=120)[0].split() for p in procs]
    assert sorted(o[0] for o in outs) == ["REFUSED", "SAVED"], outs
    winner = next(int(o[1]) for o in outs if o[0] == "SAVED")
    assert SimulationResult.load(path).t.size == winner
    assert os.listdir(tmp_path) == ["r.nc"]


def test_views_of_edge_results(run):                               # pins behaviour
    one = one_sample(run)
    assert one.to_xarray().sizes["time"] == 1
    assert len(one.to_dataframe()) == 1 * (10 * 2 + 1)
    nan = dataclasses.replace(run, alpha=run.alpha * np.nan)
    assert nan.to_dataframe().query("quantity == 'alpha'").value.isna().all()


@pytest.mark.parametrize("value", [5e-324, 1e-310])
def test_plot_of_subnormal_values_draws(run, value):
    import matplotlib.pyplot as plt
    fig = dataclasses.replace(run, alpha=np.full_like(run.alpha, value)).plot("alpha")
    label = fig.axes[0].get_ylabel()
    assert "10^{-300}" in label
    plt.close(fig)


def test_nan_sign_and_payload_in_settings_and_logs_are_kept(run, tmp_path):
    import struct
    from momex_opt.mpc.log import MPCLog
    neg = struct.unpack("<d", struct.pack("<Q", 0xfff8000000000000))[0]   # inf - inf on x86
    pay = struct.unpack("<d", struct.pack("<Q", 0x7ff8000000000123))[0]
    log = MPCLog(t=[0.0, 60.0], solve_time=[0.1, 0.1], status=["ok", "ok"],
                 iterations=[1, 1], fallback=[False, False], objective=[neg, pay],
                 action=["mpc", "mpc"])
    res = dataclasses.replace(run, settings={**run.settings, "neg": neg, "pay": (pay,)},
                              controller_logs={"mpc": log})
    back = SimulationResult.load(res.save(tmp_path / "r.nc"))
    assert_same(res, back)
    with pytest.raises(ValueError):
        simio.loads('{"__float__": "zz"}')


def test_subclasses_are_refused_not_degraded(run, tmp_path):
    import collections
    import enum

    class Mode(str, enum.Enum):
        FAST = "fast"
    Pair = collections.namedtuple("Pair", "a b")
    for value in (Mode.FAST, Pair(1, 2), collections.OrderedDict(a=1),
                  {Mode.FAST: 1}, np.ma.masked_array([1.0, 2.0], mask=[True, False])):
        res = dataclasses.replace(run, settings={**run.settings, "x": value})
        with pytest.raises(InputError, match="no file form"):
            res.save(tmp_path / "r.nc")
    assert os.listdir(tmp_path) == []


def test_registered_log_with_an_unstorable_field_is_refused_clearly(run, tmp_path):
    from momex_opt.mpc.log import MPCLog
    log = MPCLog(t=[0.0], solve_time=[0.1], status=[{"set"}], iterations=[1],
                 fallback=[False], objective=[1.0], action=["mpc"])
    res = dataclasses.replace(run, controller_logs={"mpc": log})
    with pytest.raises(InputError, match="controller_logs.*set"):
        res.save(tmp_path / "r.nc")
    assert os.listdir(tmp_path) == []


def test_huge_sparse_file_is_refused_without_reading_it(tmp_path):
    path = tmp_path / "sparse.nc"
    with open(path, "wb") as f:
        f.truncate(50 * 2 ** 30)                     # 50 GiB of holes, no disk used
    code = textwrap.dedent(f"""
        import resource
        from momex_opt.sim import SimulationResult
        from momex_opt.exceptions import InputError
        resource.setrlimit(resource.RLIMIT_AS, (3 * 2**30, 3 * 2**30))
        try:
            SimulationResult.load({str(path)!r})
        except InputError as e:
            print("REFUSED", e)
    """)
    out = subprocess.run([PY, "-c", code], capture_output=True, text=True, timeout=120)
    assert "REFUSED" in out.stdout and "not a readable" in out.stdout, out.stderr[-2000:]


@pytest.mark.skipif(not os.path.exists("/proc/self/status"), reason="needs Linux /proc")
def test_save_does_not_open_the_umask_to_other_threads(run, tmp_path, monkeypatch):
    calls = []
    real = os.umask
    monkeypatch.setattr(os, "umask", lambda m: calls.append(m) or real(m))
    old = real(0o027)
    try:
        path = run.save(tmp_path / "r.nc")
    finally:
        real(old)
    assert 0 not in calls, calls           # never a moment with umask 0
    assert os.stat(path).st_mode & 0o777 == 0o640


def test_compressed_copy_of_a_result_still_loads(run, good, tmp_path):   # pins behaviour
    # what nccopy -d9 would make: the declared-size guard must let it through
    ds = xr.open_dataset(good, engine="h5netcdf", mask_and_scale=False).load()
    enc = {v: {"zlib": True, "complevel": 9, "_FillValue": None} for v in ds.data_vars
           if ds[v].dtype.kind == "f"}
    path = tmp_path / "gz.nc"
    ds.to_netcdf(path, engine="h5netcdf", encoding=enc)
    assert_same(run, SimulationResult.load(path))
