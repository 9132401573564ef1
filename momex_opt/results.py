"""Writing results without overwriting anything a user wrote.

A run writes into a private folder built beside its final place and renamed into
place in one step (:func:`staged_run_dir`); single files are written to a temporary
name and linked into place (:func:`write_atomic`), never over an existing file.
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
    tmp = Path(tempfile.mkdtemp(dir=parent, prefix=f".{prefix}-", suffix=".partial"))
    holder = {"path": None}
    try:
        yield tmp, holder
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    k = 0
    while True:
        final = parent / (f"{prefix}-{stamp}" + (f"-{k}" if k else ""))
        try:
            os.mkdir(final)
            break
        except FileExistsError:
            k += 1
    os.chmod(tmp, 0o777 & ~_umask())    # mkdtemp makes it private (0700)
    os.rename(tmp, final)
    holder["path"] = final


def _umask():
    mask = os.umask(0)
    os.umask(mask)
    return mask


def write_atomic(path, data):
    """Write ``data`` (str or bytes) to ``path`` via a temporary file and a rename.

    Raises ``FileExistsError`` if ``path`` exists: results never replace a file.
    """
    path = Path(path)
    if path.exists():
        raise FileExistsError(f"{path} exists; results are written to new files only")
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode, **({} if mode == "wb" else {"encoding": "utf-8"})) as f:
            f.write(data)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it private (0600)
        os.link(tmp, path)  # fails if path appeared meanwhile
    finally:
        os.unlink(tmp)
    return path


def write_json(path, obj):
    """Atomically write ``obj`` as indented JSON (inf written as the string "inf")."""
    return write_atomic(path, json.dumps(_clean(obj), indent=2) + "\n")


def save_figure(fig, path, dpi=130):
    """Atomically save a matplotlib figure as PNG and close it."""
    import io

    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    plt.close(fig)
    return write_atomic(path, buf.getvalue())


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
