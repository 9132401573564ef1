"""Writing results without overwriting anything a user wrote.

A run writes into a private folder built beside its final place and renamed into
place in one step (:func:`staged_run_dir`); single files are written to a temporary
name and linked into place (:func:`write_atomic`), never over an existing file unless
the caller asks for it (``overwrite=True``, the CLI's ``--force``: an atomic replace).
:func:`next_free_path` finds, and reserves, the next free numbered name
(``fig.png`` -> ``fig-1.png``).
"""

import contextlib
import datetime as _dt
import json
import os
from pathlib import Path
import shutil
import tempfile


@contextlib.contextmanager
def staged_run_dir(parent, prefix="run"):
    """Build a run's results in a private folder, then move it into place at once.

    Yields a temporary folder ``parent/.prefix-*.partial`` to write into. On success it
    is renamed to a new ``parent/prefix-YYYYmmdd-HHMMSS[-k]`` (the name is reserved
    with ``os.mkdir``, which never reuses a folder, and the rename onto that empty
    folder is atomic), and ``holder["path"]`` names it. On error the partial folder is
    removed and nothing else is touched.

    Yields
    ------
    tmp : pathlib.Path
    holder : dict
    """
    parent = Path(parent)
    parent.mkdir(parents=True, exist_ok=True)
    try:
        limit = os.pathconf(parent, "PC_NAME_MAX")
    except (OSError, ValueError):
        limit = 255
    # both ".PREFIX-XXXXXXXX.partial" and "PREFIX-YYYYmmdd-HHMMSS-kkkkk" must fit the file
    # system's name limit (a long problem file name makes a long prefix)
    while prefix and len(os.fsencode(prefix)) > limit - 24:
        prefix = prefix[:-1]
    tmp = Path(tempfile.mkdtemp(dir=parent, prefix=f".{prefix}-", suffix=".partial"))
    holder = {"path": None}
    try:
        yield tmp, holder
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    final = None
    try:
        stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        k = 0
        while True:
            cand = parent / (f"{prefix}-{stamp}" + (f"-{k}" if k else ""))
            try:
                os.mkdir(cand)
                final = cand
                break
            except FileExistsError:
                k += 1
        os.chmod(tmp, 0o777 & ~_umask())    # mkdtemp makes it private (0700)
        os.rename(tmp, final)
    except BaseException:     # an error or Ctrl-C while moving into place: leave nothing
        shutil.rmtree(tmp, ignore_errors=True)
        if final is not None:
            with contextlib.suppress(OSError):
                os.rmdir(final)             # only the empty folder reserved above
        raise
    holder["path"] = final


def _umask():
    """The process umask, read without changing it where the system tells it (Linux
    /proc): os.umask(0) would leave every other thread creating files world-writable
    until it is restored."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o077)                     # the safe value in the meantime
    os.umask(mask)
    return mask


def write_atomic(path, data, overwrite=False):
    """Write ``data`` (str or bytes) to ``path`` via a temporary file in the same folder.

    Parameters
    ----------
    path : str or path-like
        The file to write.
    data : str or bytes
        Text (written as UTF-8) or bytes.
    overwrite : bool
        False (default): the temporary file is hard-linked to ``path``, which fails if
        ``path`` exists, even if another process creates it meanwhile. True: the
        temporary file is renamed over ``path`` in one step (``os.replace``), so a reader
        sees the old file or the new one, never a partial one; a folder at ``path`` is
        still refused.

    Returns
    -------
    pathlib.Path

    Raises
    ------
    FileExistsError
        ``path`` exists and ``overwrite`` is False: results never replace a file unless
        asked to.
    IsADirectoryError
        ``path`` is a folder (with ``overwrite=True``).
    """
    path = Path(path)
    if not overwrite and (path.exists() or path.is_symlink()):
        raise FileExistsError(f"{path} exists; results are written to new files only "
                              f"(overwrite=True replaces it)")
    if overwrite and path.is_dir() and not path.is_symlink():
        raise IsADirectoryError(f"{path} is a folder; overwrite=True replaces files only")
    mode = "wb" if isinstance(data, bytes) else "w"
    # the temporary name must fit the file system's name limit whatever the final name's
    # length: at most 32 characters of it are kept (".NAME." + 8 random + ".tmp")
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name[:32]}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode, **({} if mode == "wb" else {"encoding": "utf-8"})) as f:
            f.write(data)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it private (0600)
        if overwrite:
            os.replace(tmp, path)        # atomic; tmp is gone afterwards
            return path
        os.link(tmp, path)  # fails if path appeared meanwhile
    finally:
        if os.path.lexists(tmp):
            os.unlink(tmp)
    return path


def write_json(path, obj, overwrite=False):
    """Atomically write ``obj`` as indented JSON (inf written as the string "inf").

    ``overwrite`` as in :func:`write_atomic` (default False: a new file only)."""
    return write_atomic(path, json.dumps(_clean(obj), indent=2) + "\n", overwrite=overwrite)


def summary_text(summary):
    """A result's JSON-ready ``summary()`` as indented JSON text (the results' ``__str__``)."""
    return json.dumps(_clean(summary), indent=2)


def save_figure(fig, path, dpi=130, overwrite=False):
    """Atomically save a matplotlib figure as PNG and close it.

    ``overwrite`` as in :func:`write_atomic` (default False: a new file only)."""
    import io

    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return write_atomic(path, buf.getvalue(), overwrite=overwrite)


#: Most numbered names :func:`next_free_path` tries before giving up.
MAX_FREE_NAME_TRIES = 10_000


def next_free_path(path, reserve=True):
    """The first of ``path``, ``stem-1.suffix``, ``stem-2.suffix``, ... that is free.

    ``fig.png`` -> ``fig.png`` if there is none, else ``fig-1.png``, ``fig-2.png``, ...;
    only the last suffix moves (``a.certificate.json`` -> ``a.certificate-1.json``).

    Parameters
    ----------
    path : str or path-like
        The wanted file name; its folder must exist.
    reserve : bool
        True (default, race-safe): the name is taken by creating an empty file there
        with ``O_CREAT | O_EXCL``, which fails if any other process created it first, so
        two concurrent callers never get the same name. Fill the reserved file with
        ``write_atomic(p, data, overwrite=True)`` (an atomic replace of the empty
        placeholder) or remove it. False: only looks (the name may be taken before it
        is used).

    Returns
    -------
    pathlib.Path

    Raises
    ------
    FileExistsError
        All of :data:`MAX_FREE_NAME_TRIES` numbered names are taken. (A numbered name
        longer than the file system allows has its stem shortened to fit.)
    FileNotFoundError
        The folder does not exist.
    """
    path = Path(path)
    try:
        limit = os.pathconf(path.parent, "PC_NAME_MAX")
    except FileNotFoundError:
        raise FileNotFoundError(f"{path}: the folder {path.parent} does not exist") from None
    except (OSError, ValueError):
        limit = 255
    for k in range(MAX_FREE_NAME_TRIES + 1):
        cand = path if k == 0 else path.with_name(_numbered(path.stem, k, path.suffix, limit))
        if not reserve:
            if not (cand.exists() or cand.is_symlink()):
                return cand
            continue
        try:
            fd = os.open(cand, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        return cand
    raise FileExistsError(f"{path}: it and {MAX_FREE_NAME_TRIES} numbered names "
                          f"({path.stem}-1{path.suffix}, ...) exist")


def _numbered(stem, k, suffix, limit):
    """``stem-k.suffix``, the stem shortened (whole characters) to fit ``limit`` bytes."""
    tail = f"-{k}{suffix}"
    while stem and len(os.fsencode(stem + tail)) > limit:
        stem = stem[:-1]
    return stem + tail


def _clean(obj):
    import math

    import numpy as np

    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _clean(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        if math.isnan(v):
            return "nan"
        return v
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


# --- provenance ---------------------------------------------------------------------

MANIFEST_NAME = "manifest.json"
MANIFEST_FORMAT = "momex_opt.manifest/1"

#: distributions whose versions every manifest records (missing ones are recorded as None)
MANIFEST_PACKAGES = ("momex_opt", "numpy", "scipy", "control", "casadi", "cvxpy", "clarabel",
                     "scs", "osqp", "matplotlib", "tqdm", "xarray", "h5netcdf", "pandas",
                     "dask", "distributed", "pyarrow", "highspy")


def versions(packages=MANIFEST_PACKAGES):
    """``{"python": ..., "platform": ..., name: version or None}`` of the running interpreter."""
    import importlib.metadata as md
    import platform
    import sys

    out = {"python": sys.version.split()[0], "implementation": platform.python_implementation(),
           "platform": platform.platform()}
    for name in packages:
        try:
            out[name] = md.version(name)
        except md.PackageNotFoundError:
            out[name] = None
    return out


def git_commit(path=None):
    """``{"commit": sha, "dirty": bool}`` of the git checkout holding ``path`` (default:
    this package's source), or None outside a checkout or without git."""
    import subprocess

    where = Path(path) if path is not None else Path(__file__).resolve().parent
    if where.is_file():
        where = where.parent
    # the checkout is found from ``where`` alone: GIT_DIR, GIT_WORK_TREE, ... of the caller
    # (git hooks, rebase -x, CI) would name another repository
    env = {k: v for k, v in os.environ.items() if not k.startswith("GIT_")}
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=where, capture_output=True,
                             text=True, timeout=10, env=env)
        if sha.returncode != 0:
            return None
        if path is None:    # an installed copy inside some checkout (a venv) is not its commit
            tracked = subprocess.run(["git", "ls-files", "--error-unmatch", "__init__.py"],
                                     cwd=where, capture_output=True, text=True, timeout=10,
                                     env=env)
            if tracked.returncode != 0:
                return None
        st = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=where,
                            capture_output=True, text=True, timeout=10, env=env)
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": sha.stdout.strip(), "dirty": bool(st.stdout.strip()) if st.returncode == 0
            else None}


def file_sha256(path):
    """Hex SHA-256 of a file's bytes."""
    import hashlib

    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def file_record(path):
    """``{"path": absolute path, "sha256": hex}`` of an input file, taken when it is read
    (so a file edited later in a run is recorded as the run used it); pass these to
    :func:`build_manifest` as ``problem_files``."""
    return {"path": str(Path(path).resolve()), "sha256": file_sha256(path)}


def build_manifest(call, *, problem_files=(), seeds=None, started=None, finished=None,
                   extra=None):
    """The provenance record of a run (see :func:`write_manifest`).

    Parameters
    ----------
    call : str or sequence of str
        The exact command line (``sys.argv``) or a Python call written out, e.g.
        ``"simulate(eq, orbit, 3 * T, j2=True)"``.
    problem_files : sequence of path-like or dict
        Input files; each is recorded with its absolute path and SHA-256 (a path is
        hashed now; a :func:`file_record` taken when the file was read is used as is).
    seeds : dict or int or None
        Every random seed the run used (``{"root": 1234}``), None if it used none.
    started, finished : float, optional
        ``time.time()`` stamps; ``wall_time_s`` is their difference.
    extra : dict, optional
        Further fields (scheduler, worker count, quick-mode skips, ...).

    Returns
    -------
    dict
        ``format, momex_opt, call, git, python, versions, problem_files, seeds,
        started_utc, finished_utc, wall_time_s`` and ``extra``'s keys.
    """
    import sys
    import time

    if finished is None:
        finished = time.time()
    if not isinstance(call, str):
        call = [str(a) for a in call]
    ver = versions()
    files = []
    for p in problem_files:
        files.append(dict(p) if isinstance(p, dict) else file_record(p))

    def utc(stamp):
        if stamp is None:
            return None
        return _dt.datetime.fromtimestamp(stamp, _dt.timezone.utc).isoformat(timespec="seconds")

    out = {
        "format": MANIFEST_FORMAT,
        "momex_opt": ver.get("momex_opt"),
        "call": call,
        "cwd": os.getcwd(),
        "executable": sys.executable,
        "git": git_commit(),
        "python": ver["python"],
        "versions": ver,
        "problem_files": files,
        "seeds": seeds,
        "started_utc": utc(started),
        "finished_utc": utc(finished),
        "wall_time_s": None if started is None else float(finished - started),
    }
    for k, v in (extra or {}).items():
        if k in out:
            raise ValueError(f"build_manifest: extra key {k!r} would replace a manifest field")
        out[k] = v
    return out


def write_manifest(folder, call, **kwargs):
    """Write :func:`build_manifest` ``(call, **kwargs)`` as ``folder/manifest.json``
    (a new file, atomically) and return its path."""
    return write_json(Path(folder) / MANIFEST_NAME, build_manifest(call, **kwargs))
