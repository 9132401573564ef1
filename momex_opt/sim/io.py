"""Result files: simulation results as xarray datasets, NetCDF files and data frames.

A :class:`~momex_opt.sim.SimulationResult` (and, through the same helpers,
:class:`~momex_opt.ocp.ReconfigurationSolution`) becomes an :class:`xarray.Dataset`
with named dimensions and unit attributes (:func:`simulation_to_xarray`), a NetCDF-4
file (:func:`write_netcdf`, engine ``h5netcdf``) and a long-form
:class:`pandas.DataFrame` (:func:`simulation_to_dataframe`).

Exactness
---------
Arrays are stored as they are (float64 and int64 HDF5 datasets, no fill values, no
packing), so a load gives them back byte for byte, NaN and infinities included. Every
other field (settings, event times, controller logs, history records) is stored as JSON
in a typed form (:func:`dumps` / :func:`loads`): Python floats through their shortest
round-trip ``repr`` (a NaN with its sign or payload set as its 8 bytes in hex), numpy
scalars and arrays as their raw bytes in base64 with the dtype, tuples and non-string
keys tagged, so each value comes back with its type and bits. Only the exact built-in
types (and plain ndarrays) are encoded: a subclass (str enum, namedtuple, masked
array, ...) has no file form. The decoder refuses any tagged object with other keys,
a bad shape or invalid base64.

Loading
-------
The file is opened once and read through that descriptor (a FIFO or device is
refused without blocking). It is refused unless it holds only hard-linked datasets
in its root group, none with external or virtual storage, declaring at most
:data:`MAX_EXPANSION` times the file size; the labels of ``state``, ``axis`` and
``eci_state`` must be in their saved order, and the decoded fields of their types.

File layout, format ``momex_opt.SimulationResult`` version 1
-------------------------------------------------------------
Dimensions ``time``, ``satellite``, ``state`` (x, y, z, vx, vy, vz), ``axis`` (x, y, z),
``link``, ``end`` (the two satellites of a link), ``eci_state``. Variables ``hill``,
``alpha``, ``thrust``, ``delta_v_history``, ``reference``, ``delta_v``, ``propellant``
(absent when the run had no ``isp``), ``equilibrium_{masses,positions,links,alpha}``.
Attributes ``momex_opt_format``, ``momex_opt_format_version``, ``status``, ``message``,
``solver``, ``success``, ``nfev``, ``solve_time``, ``equilibrium_orbit_radius``,
``equilibrium_orbit_mu`` and the JSON attributes ``settings``, ``t_events``,
``controller_logs``, ``versions``.

Controller logs
---------------
A log type is stored only if it is registered with :func:`register_log_type` (a
dataclass whose fields are rebuilt by ``cls(**fields)``; :class:`momex_opt.mpc.MPCLog`
registers itself). Saving a result with any other log raises
:class:`~momex_opt.exceptions.InputError` naming it: a log is never silently dropped.
"""

import base64
import dataclasses
import json
import os
from pathlib import Path
import stat
import struct
import tempfile

import numpy as np

from ..exceptions import InputError
from ..results import _umask
from ..formation import Equilibrium
from ..orbit import Orbit

FORMAT_ATTR = "momex_opt_format"
VERSION_ATTR = "momex_opt_format_version"
#: Format name and version of simulation result files.
SIM_FORMAT, SIM_VERSION = "momex_opt.SimulationResult", 1
#: Names of the Hill state components, and their units.
STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz")
STATE_UNITS = ("m", "m", "m", "m/s", "m/s", "m/s")
AXIS_NAMES = ("x", "y", "z")
ECI_NAMES = ("X", "Y", "Z", "VX", "VY", "VZ")

#: Registered controller-log types, ``{name: class}`` (see :func:`register_log_type`).
LOG_TYPES = {}


# ------------------------------------------------------------------ typed JSON
def register_log_type(cls):
    """Allow controller logs of dataclass ``cls`` in result files; returns ``cls``.

    The log is stored as its fields (each through :func:`dumps`) and rebuilt with
    ``cls(**fields)``; the key is the class name.
    """
    if not (isinstance(cls, type) and dataclasses.is_dataclass(cls)):
        raise InputError(f"register_log_type({cls!r}): a log type must be a dataclass",
                         field="cls")
    LOG_TYPES[cls.__name__] = cls
    return cls


_NAN_BITS = struct.pack("<d", float("nan"))


def _encode(obj):
    if type(obj) is float and obj != obj and struct.pack("<d", obj) != _NAN_BITS:
        # a NaN with its sign bit or a payload set (inf - inf is -nan on x86): JSON's
        # NaN would drop them
        return {"__float__": struct.pack("<d", obj).hex()}
    # exact types only: a subclass (a str enum, a namedtuple, an OrderedDict) would come
    # back as its base class, so it has no file form
    if obj is None or type(obj) in (str, bool, int, float):
        return obj
    if type(obj) is np.ndarray:          # not a masked array (its mask would be lost)
        if obj.dtype.kind not in "biuf":
            raise TypeError(f"an array of dtype {obj.dtype} (only numbers and booleans)")
        # tobytes() is C order whatever the layout; not np.ascontiguousarray, which
        # turns a 0-d array into shape (1,)
        return {"__ndarray__": obj.dtype.str, "shape": list(obj.shape),
                "b64": base64.b64encode(obj.tobytes()).decode("ascii")}
    if isinstance(obj, np.generic) and obj.dtype.kind in "biuf":
        return {"__npscalar__": obj.dtype.str,
                "b64": base64.b64encode(obj.tobytes()).decode("ascii")}
    if type(obj) is list:
        return [_encode(v) for v in obj]
    if type(obj) is tuple:
        return {"__tuple__": [_encode(v) for v in obj]}
    if type(obj) is dict:
        if all(type(k) is str and not k.startswith("__") for k in obj):
            return {k: _encode(v) for k, v in obj.items()}
        return {"__items__": [[_encode(k), _encode(v)] for k, v in obj.items()]}
    if dataclasses.is_dataclass(obj) and type(obj).__name__ in LOG_TYPES \
            and LOG_TYPES[type(obj).__name__] is type(obj):
        return {"__log__": type(obj).__name__,
                "fields": {f.name: _encode(getattr(obj, f.name))
                           for f in dataclasses.fields(obj) if f.init}}
    raise TypeError(f"a {type(obj).__module__}.{type(obj).__qualname__}")


#: The keys of each tagged object, exactly.
_TAG_KEYS = {"__ndarray__": {"__ndarray__", "shape", "b64"},
             "__npscalar__": {"__npscalar__", "b64"}, "__tuple__": {"__tuple__"},
             "__items__": {"__items__"}, "__log__": {"__log__", "fields"},
             "__float__": {"__float__"}}


def _b64(text):
    if not isinstance(text, str):
        raise ValueError(f"b64 = {text!r} is not a string")
    return base64.b64decode(text, validate=True)     # no silently skipped characters


def _numeric_dtype(text, what):
    if not isinstance(text, str):
        raise ValueError(f"{what} dtype {text!r} is not a string")
    dt = np.dtype(text)
    if dt.kind not in "biuf":
        raise ValueError(f"{what} dtype {dt}")
    return dt


def _decode(obj):
    if isinstance(obj, list):
        return [_decode(v) for v in obj]
    if not isinstance(obj, dict):
        return obj
    tags = [k for k in _TAG_KEYS if k in obj]
    if tags and (len(tags) > 1 or set(obj) != _TAG_KEYS[tags[0]]):
        raise ValueError(f"tagged object with keys {sorted(obj)} (a {tags[0]!r} object "
                         f"has exactly {sorted(_TAG_KEYS[tags[0]])})")
    if "__ndarray__" in obj:
        dt = _numeric_dtype(obj["__ndarray__"], "array")
        shape = obj["shape"]
        if not (isinstance(shape, list) and all(type(s) is int and s >= 0 for s in shape)):
            raise ValueError(f"array shape {shape!r} is not a list of sizes >= 0")
        return np.frombuffer(_b64(obj["b64"]), dtype=dt).reshape(tuple(shape)).copy()
    if "__npscalar__" in obj:
        dt = _numeric_dtype(obj["__npscalar__"], "scalar")
        data = _b64(obj["b64"])
        if len(data) != dt.itemsize:
            raise ValueError(f"scalar of dtype {dt} with {len(data)} bytes")
        return np.frombuffer(data, dtype=dt)[0]
    if "__float__" in obj:
        bits = obj["__float__"]
        if not (isinstance(bits, str) and len(bits) == 16):
            raise ValueError(f"__float__ {bits!r} is not 16 hex digits")
        return struct.unpack("<d", bytes.fromhex(bits))[0]
    if "__tuple__" in obj:
        if not isinstance(obj["__tuple__"], list):
            raise ValueError("__tuple__ is not a list")
        return tuple(_decode(v) for v in obj["__tuple__"])
    if "__items__" in obj:
        return {_decode(k): _decode(v) for k, v in obj["__items__"]}
    if "__log__" in obj:
        cls = LOG_TYPES.get(obj["__log__"])
        if cls is None:
            raise ValueError(f"controller log type {obj['__log__']!r} is not registered "
                             f"(known: {sorted(LOG_TYPES)})")
        return cls(**{k: _decode(v) for k, v in obj["fields"].items()})
    return {k: _decode(v) for k, v in obj.items()}


def dumps(obj):
    """``obj`` as typed JSON text that :func:`loads` turns back into an equal object
    of the same types, bit for bit (see the module docstring).

    Raises
    ------
    TypeError
        ``obj`` holds something without a file form (the message names its type).
    """
    return json.dumps(_encode(obj), allow_nan=True)


def loads(text):
    """Inverse of :func:`dumps`; raises ``ValueError`` on malformed text."""
    try:
        return _decode(json.loads(text))
    except RecursionError:
        raise ValueError("malformed typed JSON (nested too deeply)") from None
    except (TypeError, KeyError, AttributeError, IndexError) as e:
        raise ValueError(f"malformed typed JSON ({type(e).__name__}: {e})") from None


# ----------------------------------------------------------------- file access
def _as_path(path):
    if not isinstance(path, (str, os.PathLike)):
        raise InputError(f"path = {path!r}: must be a str or os.PathLike", field="path")
    if "\x00" in os.fsdecode(os.fspath(path)):
        raise InputError(f"path = {path!r}: holds a NUL character", field="path")
    return Path(path)


def _check_storable(ds):
    """Refuse, before anything is written, what the file cannot hold or the load would
    refuse: a string with NUL or an unpaired surrogate (HDF5 strings are NUL-ended
    UTF-8), an integer beyond int64, a numeric array that is not native float64 or int64."""
    def check_text(where, v):
        if "\x00" in v:
            raise InputError(f"{where} = {v!r:.60} holds a NUL character, which a result "
                             f"file cannot store", field=where)
        try:
            v.encode("utf-8")
        except UnicodeEncodeError:
            raise InputError(f"{where} = {v!r:.60} is not valid Unicode (an unpaired "
                             f"surrogate)", field=where) from None

    for name, v in ds.attrs.items():
        if isinstance(v, str):
            check_text(name, v)
        elif isinstance(v, int) and not -2 ** 63 <= v < 2 ** 63:
            raise InputError(f"{name} = {v}: beyond the int64 range of a result file",
                             field=name)
    for name, var in ds.variables.items():
        if var.dtype.kind in "biufc" and var.dtype not in (np.dtype(np.float64),
                                                           np.dtype(np.int64)):
            raise InputError(f"{name} has dtype {var.dtype}: result files store float64 "
                             f"(and int64 indices) arrays; convert it with "
                             f"np.asarray(..., dtype=np.float64)", field=name)
        if var.dtype.kind in "OUS":
            for v in np.ravel(var.values):
                if isinstance(v, str):
                    check_text(name, v)


def write_netcdf(ds, path, overwrite=False):
    """Write ``ds`` to ``path`` as NetCDF-4 (engine h5netcdf), atomically.

    The file is written under a temporary name in the same folder and linked into
    place (refused if ``path`` exists meanwhile) or, with ``overwrite=True``, renamed
    over it. No fill values or packing: arrays are stored byte for byte.

    Parameters
    ----------
    ds : xarray.Dataset
    path : str or os.PathLike
    overwrite : bool
        Replace an existing file (never a folder).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    InputError
        ``path`` exists (and ``overwrite`` is False), is a folder, pipe, socket or
        device, is a dangling symbolic link (and ``overwrite`` is False), holds a NUL,
        or its folder does not exist; or ``ds`` holds what a file cannot store (a
        string with NUL or an unpaired surrogate, an integer beyond int64, a numeric
        array other than native float64 / int64).
    """
    path = _as_path(path)
    if not isinstance(overwrite, (bool, np.bool_)):
        raise InputError(f"overwrite = {overwrite!r}: must be True or False",
                         field="overwrite")
    if path.is_dir():
        raise InputError(f"path = {str(path)!r} is a folder: give a file name (.nc)",
                         field="path")
    if path.is_symlink() and not path.exists() and not overwrite:
        raise InputError(f"path = {str(path)!r} is a symbolic link to a missing file "
                         f"({os.readlink(path)!r}): results are written to new files only "
                         f"(pass overwrite=True to replace the link)", field="path")
    if path.exists() and not path.is_file():
        raise InputError(f"path = {str(path)!r} exists and is not a regular file (a pipe, "
                         f"socket or device): it is never replaced", field="path")
    if path.exists() and not overwrite:
        raise InputError(f"path = {str(path)!r} exists: results are written to new files "
                         f"only (pass overwrite=True to replace it)", field="path")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"path = {str(path)!r}: its folder {str(parent)!r} does not exist",
                         field="path")
    _check_storable(ds)
    # the temporary name stays within NAME_MAX (255 bytes) for any valid file name
    fd, tmp = tempfile.mkstemp(dir=parent, prefix=f".{path.name[:40]}.", suffix=".tmp")
    os.close(fd)
    try:
        encoding = {name: {"_FillValue": None} for name in ds.variables}
        ds.to_netcdf(tmp, engine="h5netcdf", encoding=encoding)
        os.chmod(tmp, 0o666 & ~_umask())       # mkstemp makes it private (0600)
        if overwrite:
            os.replace(tmp, path)
        else:
            try:
                os.link(tmp, path)
            except FileExistsError:
                raise InputError(f"path = {str(path)!r} appeared while writing: results "
                                 f"are written to new files only", field="path") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def _open_file(path):
    """``path`` opened once for binary reading, refused unless it is a regular file:
    the file checked is the file read (no race with a rename), and a FIFO or device
    swapped in is refused instead of blocking ``open``. Returns ``(file, size)``."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(path, flags)
    except (FileNotFoundError, NotADirectoryError):
        raise InputError(f"{path}: no such file", field="path") from None
    except OSError as e:
        raise InputError(f"{path}: cannot be opened ({e.strerror})", field="path") from None
    st = os.fstat(fd)
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise InputError(f"{path}: not a regular file (a folder, device or pipe)",
                         field="path")
    return os.fdopen(fd, "rb"), st.st_size


#: Largest ratio of declared data to file size accepted by a load (compressed copies
#: of a result, e.g. by nccopy -d, stay well below it).
MAX_EXPANSION = 64


def _check_layout(fh, path, size):
    """Refuse an HDF5 file laid out unlike :func:`write_netcdf`'s: only datasets, hard
    linked in the root group; none with external or virtual storage (which would read
    other files); declared data at most :data:`MAX_EXPANSION` times the file size
    (plus 1 MiB), so a small file cannot make load allocate gigabytes (save writes
    uncompressed data: its files declare less than they hold)."""
    import h5py

    def fail(what):
        raise InputError(f"{path}: {what}: not a momex_opt result file", field="path")

    try:
        f = h5py.File(fh, "r")
    except Exception:         # not HDF5: reported by the NetCDF reader below
        return
    declared = 0
    with f:
        for name in f:
            link = f.get(name, getlink=True)
            if isinstance(link, h5py.ExternalLink):
                fail(f"{name!r} is an external link (to {link.filename!r})")
            if not isinstance(link, h5py.HardLink):
                fail(f"{name!r} is a {type(link).__name__}")
            obj = f.get(name)
            if not isinstance(obj, h5py.Dataset):
                fail(f"it holds a group {name!r}")
            if obj.external:
                fail(f"variable {name!r} has external storage (in {obj.external[0][0]!r})")
            if obj.is_virtual:
                fail(f"variable {name!r} is a virtual dataset (data in other files)")
            declared += obj.size * obj.dtype.itemsize
        if declared > MAX_EXPANSION * size + 2 ** 20:
            fail(f"it declares {declared} bytes of data in a file of {size} bytes")


def read_netcdf(path, fmt, version):
    """Open a result file written by :func:`write_netcdf` and check its format.

    Returns
    -------
    FileReader
        The dataset, loaded into memory (the file is closed), with checked accessors.

    Raises
    ------
    InputError
        Not a regular file, not a readable NetCDF-4/HDF5 file (corrupt or truncated),
        laid out unlike a result (groups, links, external or virtual storage, far more
        data declared than held), not a momex_opt result, a result of another kind, or
        a newer format version; the message names the file.
    """
    import xarray as xr

    path = _as_path(path)
    fh, size = _open_file(path)
    with fh:
        _check_layout(fh, path, size)
        try:
            fh.seek(0)
            with xr.open_dataset(fh, engine="h5netcdf", mask_and_scale=False,
                                 decode_times=False, decode_timedelta=False,
                                 cache=False) as ds:
                ds = ds.load()
        except Exception as e:    # h5py/h5netcdf raise OSError, ValueError, KeyError, ...
            raise InputError(f"{path}: not a readable NetCDF-4/HDF5 file, corrupt or "
                             f"truncated ({type(e).__name__}: {e})", field="path") from None
    got = ds.attrs.get(FORMAT_ATTR)
    if got is None:
        raise InputError(f"{path}: not a momex_opt result file (no {FORMAT_ATTR!r} "
                         f"attribute)", field="path")
    if got != fmt:
        raise InputError(f"{path}: holds a {got!r}, not a {fmt!r}", field="path")
    ver = ds.attrs.get(VERSION_ATTR)
    if not isinstance(ver, (int, np.integer)) or isinstance(ver, (bool, np.bool_)):
        raise InputError(f"{path}: attribute {VERSION_ATTR!r} = {ver!r} is not an integer",
                         field="path")
    if ver > version:
        raise InputError(f"{path}: format {fmt} version {int(ver)} is newer than this "
                         f"momex_opt reads (version {version}): upgrade momex_opt",
                         field="path")
    if ver < 1:
        raise InputError(f"{path}: format version {int(ver)} is not a valid version (>= 1)",
                         field="path")
    return FileReader(ds, path)


class FileReader:
    """Checked access to the variables and attributes of a loaded result dataset: each
    missing or mistyped item raises :class:`InputError` naming the file and the item."""

    def __init__(self, ds, path):
        self.ds, self.path = ds, path

    def fail(self, what):
        """Raise :class:`InputError` ``"<file>: <what>"``."""
        raise InputError(f"{self.path}: {what}", field="path")

    def array(self, name, dims, kind="f"):
        """Variable ``name`` as a new ndarray; checks its dims and dtype (``"f"``:
        float64, ``"i"``: int64)."""
        if name not in self.ds.variables:
            self.fail(f"variable {name!r} is missing")
        var = self.ds.variables[name]
        if tuple(var.dims) != tuple(dims):
            self.fail(f"variable {name!r} has dimensions {tuple(var.dims)}, expected "
                      f"{tuple(dims)}")
        want = np.dtype(np.float64 if kind == "f" else np.int64)
        if var.dtype != want:
            self.fail(f"variable {name!r} has dtype {var.dtype}, expected {want}")
        return np.array(var.values, dtype=want)

    def labels(self, dim, names):
        """Refuse unless coordinate ``dim`` holds exactly ``names`` in order (the
        variables are read by position)."""
        got = self.ds.variables[dim].values.tolist() if dim in self.ds.variables else None
        if got != list(names):
            self.fail(f"coordinate {dim!r} = {got} is not {list(names)} (the arrays are "
                      f"read by position along it)")

    def attr(self, name, types, what):
        """Attribute ``name``; refused unless an instance of ``types`` (``what`` says which)."""
        if name not in self.ds.attrs:
            self.fail(f"attribute {name!r} is missing")
        v = self.ds.attrs[name]
        if isinstance(v, np.ndarray) and v.shape == ():
            v = v[()]
        if not isinstance(v, types) or (isinstance(v, (bool, np.bool_)) and bool not in types):
            self.fail(f"attribute {name!r} = {v!r} is not {what}")
        return v

    def text(self, name):
        """A string attribute."""
        return str(self.attr(name, (str,), "a string"))

    def integer(self, name):
        """An integer attribute, as int."""
        return int(self.attr(name, (int, np.integer), "an integer"))

    def real(self, name):
        """A real attribute, as float."""
        return float(self.attr(name, (float, np.floating), "a real number"))

    def flag(self, name):
        """A 0/1 attribute, as bool."""
        v = self.integer(name)
        if v not in (0, 1):
            self.fail(f"attribute {name!r} = {v} is not 0 or 1")
        return bool(v)

    def json(self, name):
        """A typed-JSON attribute (:func:`loads`)."""
        try:
            return loads(self.text(name))
        except ValueError as e:
            self.fail(f"attribute {name!r} is not valid typed JSON ({e})")


# ------------------------------------------------------------------ equilibria
def equilibrium_variables(eq, prefix="equilibrium"):
    """Data variables and attributes that store ``eq`` (see :func:`read_equilibrium`)."""
    variables = {
        f"{prefix}_masses": (("satellite",), np.asarray(eq.masses), {"units": "kg"}),
        f"{prefix}_positions": (("satellite", "axis"), np.asarray(eq.positions),
                                {"units": "m", "long_name": "nominal Hill-frame positions"}),
        f"{prefix}_links": (("link", "end"), np.asarray(eq.links, dtype=np.int64),
                            {"long_name": "satellite indices (0-based) of each link"}),
        f"{prefix}_alpha": (("link",), np.asarray(eq.alpha), {"units": "N"}),
    }
    attrs = {f"{prefix}_orbit_radius": float(eq.orbit.radius),
             f"{prefix}_orbit_mu": float(eq.orbit.mu)}
    return variables, attrs


def read_equilibrium(reader, prefix="equilibrium"):
    """Rebuild the :class:`Equilibrium` stored by :func:`equilibrium_variables` (its
    constructor re-checks Eq. (3); a failure is reported against the file)."""
    masses = reader.array(f"{prefix}_masses", ("satellite",))
    positions = reader.array(f"{prefix}_positions", ("satellite", "axis"))
    links = reader.array(f"{prefix}_links", ("link", "end"), kind="i")
    alpha = reader.array(f"{prefix}_alpha", ("link",))
    try:
        orbit = Orbit(radius=reader.real(f"{prefix}_orbit_radius"),
                      mu=reader.real(f"{prefix}_orbit_mu"))
        return Equilibrium(masses=masses, positions=positions,
                           links=links.reshape(-1, 2), alpha=alpha, orbit=orbit)
    except InputError as e:
        reader.fail(f"the stored {prefix} is not a valid equilibrium: {e}")


def dataset(variables, coords, attrs):
    """An :class:`xarray.Dataset` from ``{name: (dims, values, attrs)}``."""
    import xarray as xr

    return xr.Dataset({k: xr.Variable(d, v, a) for k, (d, v, a) in variables.items()},
                      coords=coords, attrs=attrs)


def _logs_json(logs, strict):
    """The controller logs as typed JSON; unregistered ones raise (``strict``) or are
    listed under ``"__not_stored__"``."""
    stored, skipped = {}, []
    for name, log in logs.items():
        cls = type(log)
        if LOG_TYPES.get(cls.__name__) is cls:
            stored[name] = log
        elif strict:
            raise InputError(
                f"controller_logs[{name!r}] is a {cls.__module__}.{cls.__qualname__}, which "
                f"has no file form (register a dataclass log type with "
                f"momex_opt.sim.io.register_log_type); the result was not saved",
                field="controller_logs")
        else:
            skipped.append(name)
    try:
        text = dumps(stored)
    except TypeError as e:
        raise InputError(f"controller_logs hold {e}, which has no file form",
                         field="controller_logs") from None
    return text, skipped


# ------------------------------------------------------------ SimulationResult
def simulation_to_xarray(res, strict=False):
    """The :class:`~momex_opt.sim.SimulationResult` ``res`` as an :class:`xarray.Dataset`.

    Parameters
    ----------
    res : SimulationResult
    strict : bool
        Raise :class:`InputError` for a controller log of an unregistered type (what
        :meth:`SimulationResult.save` does); otherwise its name is listed in the
        attribute ``controller_logs_not_stored``.

    Returns
    -------
    xarray.Dataset
        Dims ``time x satellite x state`` etc. (module docstring), SI units in each
        variable's ``units`` attribute.
    """
    from ..results import versions

    eq = res.equilibrium
    N, L = eq.nsats, eq.nlinks
    coords = {"time": ("time", np.asarray(res.t), {"units": "s", "long_name": "time"}),
              "satellite": ("satellite", np.arange(N, dtype=np.int64)),
              "link": ("link", np.arange(L, dtype=np.int64)),
              "state": ("state", list(STATE_NAMES)),
              "state_units": ("state", list(STATE_UNITS)),
              "axis": ("axis", list(AXIS_NAMES)),
              "eci_state": ("eci_state", list(ECI_NAMES))}
    variables = {
        "hill": (("time", "satellite", "state"), res.hill,
                 {"units": "m (x, y, z), m/s (vx, vy, vz)",
                  "long_name": "Hill-frame state of each satellite (x radial, y along-track, "
                               "z orbit-normal)"}),
        "alpha": (("time", "link"), res.alpha, {"units": "N",
                                                "long_name": "exchange force of each link"}),
        "thrust": (("time", "satellite", "axis"), res.thrust,
                   {"units": "m/s^2", "long_name": "thruster acceleration, Hill axes"}),
        "delta_v_history": (("time", "satellite"), res.delta_v_history,
                            {"units": "m/s", "long_name": "accumulated thruster delta-v"}),
        "reference": (("time", "eci_state"), res.reference,
                      {"units": "m (X, Y, Z), m/s (VX, VY, VZ)",
                       "long_name": "ECI state of the reference orbit"}),
        "delta_v": (("satellite",), res.delta_v, {"units": "m/s",
                                                  "long_name": "total delta-v"}),
    }
    if res.propellant is not None:
        variables["propellant"] = (("satellite",), res.propellant,
                                   {"units": "kg", "long_name": "propellant mass used"})
    ev, ea = equilibrium_variables(eq)
    variables.update(ev)
    logs, skipped = _logs_json(res.controller_logs, strict)
    try:
        settings = dumps(res.settings)
        t_events = dumps(res.t_events)
    except TypeError as e:
        raise InputError(f"settings / t_events hold {e}, which has no file form",
                         field="settings") from None
    attrs = {FORMAT_ATTR: SIM_FORMAT, VERSION_ATTR: SIM_VERSION,
             "status": res.status.value, "message": res.message, "solver": res.solver,
             "success": int(bool(res.success)), "nfev": int(res.nfev),
             "solve_time": float(res.solve_time), "settings": settings,
             "t_events": t_events, "controller_logs": logs,
             "versions": json.dumps(versions()), **ea}
    if skipped:
        attrs["controller_logs_not_stored"] = json.dumps(skipped)
    return dataset(variables, coords, attrs)


def simulation_fields(path):
    """Read a simulation result file: the keyword arguments of ``SimulationResult``
    (``status`` as its string value), each field as it was saved.

    Raises
    ------
    InputError
        See :func:`read_netcdf`; also a missing or mistyped variable or attribute, an
        inconsistent shape, or an invalid stored equilibrium.
    """
    r = read_netcdf(path, SIM_FORMAT, SIM_VERSION)
    for dim, names in (("state", STATE_NAMES), ("axis", AXIS_NAMES), ("eci_state", ECI_NAMES)):
        r.labels(dim, names)
    t = r.array("time", ("time",))
    if t.size == 0:
        r.fail("dimension 'time' is empty: a run has at least its initial sample")
    hill = r.array("hill", ("time", "satellite", "state"))
    if hill.shape[2] != 6:
        r.fail(f"variable 'hill' has {hill.shape[2]} states, expected 6")
    thrust = r.array("thrust", ("time", "satellite", "axis"))
    if thrust.shape[2] != 3:
        r.fail(f"variable 'thrust' has {thrust.shape[2]} axes, expected 3")
    eq = read_equilibrium(r)
    if hill.shape[1] != eq.nsats:
        r.fail(f"{hill.shape[1]} satellites in 'hill' but {eq.nsats} in the equilibrium")
    prop = r.array("propellant", ("satellite",)) if "propellant" in r.ds.variables else None
    ref = r.array("reference", ("time", "eci_state"))
    if ref.shape[1] != 6:
        r.fail(f"variable 'reference' has {ref.shape[1]} components, expected 6")
    fields = dict(
        t=t, hill=hill, alpha=r.array("alpha", ("time", "link")), thrust=thrust,
        delta_v_history=r.array("delta_v_history", ("time", "satellite")),
        delta_v=r.array("delta_v", ("satellite",)), propellant=prop, reference=ref,
        equilibrium=eq, success=r.flag("success"), status=r.text("status"),
        message=r.text("message"), solver=r.text("solver"), nfev=r.integer("nfev"),
        solve_time=r.real("solve_time"), t_events=r.json("t_events"),
        settings=r.json("settings"), controller_logs=r.json("controller_logs"))
    settings = fields["settings"]
    if "j2" in settings and not isinstance(settings["j2"], (bool, np.bool_)):
        r.fail(f"attribute 'settings': j2 = {settings['j2']!r:.60} is not True or False")
    for name in ("inclination", "raan"):
        v = settings.get(name)
        if v is not None and (isinstance(v, (bool, np.bool_)) or not isinstance(
                v, (int, float, np.integer, np.floating))):
            r.fail(f"attribute 'settings': {name} = {v!r:.60} is not a real number (rad)")
    if fields["nfev"] < 0:
        r.fail(f"attribute 'nfev' = {fields['nfev']} is negative")
    for name in ("t_events", "settings", "controller_logs"):
        if not isinstance(fields[name], dict):
            r.fail(f"attribute {name!r} is not a JSON object")
    for name, v in fields["t_events"].items():
        if not (isinstance(name, str) and isinstance(v, np.ndarray) and v.ndim == 1
                and v.dtype == np.float64):
            r.fail(f"attribute 't_events': entry {name!r} is not a 1-d float64 array of "
                   f"event times")
    for name, log in fields["controller_logs"].items():
        if LOG_TYPES.get(type(log).__name__) is not type(log):
            r.fail(f"attribute 'controller_logs': entry {name!r} is a "
                   f"{type(log).__name__}, not a registered log type {sorted(LOG_TYPES)}")
        bad = _mistyped_log_field(log)
        if bad:
            r.fail(f"attribute 'controller_logs': entry {name!r}: {bad}")
    return fields


def _mistyped_log_field(log):
    """Which field of a decoded log differs in type from its default (a list field that
    is not a list, ...), or None."""
    for f in dataclasses.fields(log):
        if f.default_factory is not dataclasses.MISSING:
            want = type(f.default_factory())
        elif f.default is not dataclasses.MISSING and f.default is not None:
            want = type(f.default)
        else:
            continue
        v = getattr(log, f.name)
        if not isinstance(v, want):
            return f"field {f.name!r} = {v!r:.60} is not a {want.__name__}"
    return None


def simulation_to_dataframe(res):
    """Long form of a run: one row per time, satellite (or link), quantity and axis.

    Returns
    -------
    pandas.DataFrame
        Columns ``time`` (s), ``satellite`` (0-based index; ``<NA>`` on link rows),
        ``quantity`` (``"position"``, ``"velocity"``, ``"thrust"``, ``"delta_v"``,
        ``"alpha"``), ``axis`` (``"x"``, ``"y"``, ``"z"``; ``""`` for delta-v; the link
        ``"i-j"`` for alpha), ``value`` and ``unit`` (SI). Rows: ``ntimes * (10 N + L)``.
    """
    import pandas as pd

    T, N = res.hill.shape[:2]
    L = res.alpha.shape[1]
    links = np.asarray(res.equilibrium.links)
    blocks = []

    def block(values, quantity, axes, unit, per_sat=True):
        # values: (T, K, A) with K satellites or links, A axes
        K, A = values.shape[1], values.shape[2]
        blocks.append(pd.DataFrame({
            "time": np.repeat(res.t, K * A),
            "satellite": pd.array(np.tile(np.repeat(np.arange(K), A), T) if per_sat
                                  else [pd.NA] * (T * K * A), dtype="Int64"),
            "quantity": quantity,
            "axis": np.tile(np.asarray(axes, dtype=object), T * K) if per_sat
            else np.tile(np.asarray(axes, dtype=object), T),
            "value": values.reshape(-1), "unit": unit}))

    block(res.hill[:, :, :3], "position", AXIS_NAMES, "m")
    block(res.hill[:, :, 3:], "velocity", AXIS_NAMES, "m/s")
    block(res.thrust, "thrust", AXIS_NAMES, "m/s^2")
    block(res.delta_v_history[:, :, None], "delta_v", ("",), "m/s")
    if L:
        block(res.alpha[:, :, None], "alpha", [f"{i}-{j}" for i, j in links], "N",
              per_sat=False)
    out = pd.concat(blocks, ignore_index=True)
    out["quantity"] = out["quantity"].astype(str)
    return out
