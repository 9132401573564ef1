"""Progress bars for long runs, and the package's logger.

Every loop that can take more than a few seconds (``momex reproduce``, gain studies,
long simulations, benchmarks, campaigns) goes through :func:`progress`, a thin layer
over `tqdm <https://tqdm.github.io>`_ that is **off when standard error is not a
terminal** (pipes, CI, notebooks executed headless), so logs stay clean.

Switches, strongest first:

* ``progress(..., enabled=True/False)`` at the call site;
* :func:`set_progress` (the CLI's ``--quiet`` calls ``set_progress(False)``);
* the environment variable ``MOMEX_PROGRESS`` = ``0`` / ``1``;
* otherwise on iff ``sys.stderr.isatty()``.

Messages go through :mod:`logging` under the ``"momex_opt"`` logger (:func:`get_logger`);
the package itself never prints, except the CLI's requested output.
"""

import logging
import os
import sys

_OVERRIDE = None

LOGGER_NAME = "momex_opt"


def get_logger(name=None):
    """The package logger, or its child ``momex_opt.<name>``."""
    return logging.getLogger(LOGGER_NAME if not name else f"{LOGGER_NAME}.{name}")


def set_progress(enabled):
    """Force progress bars on (True), off (False) or back to automatic (None)."""
    global _OVERRIDE
    if enabled is not None and not isinstance(enabled, bool):
        raise TypeError(f"set_progress: enabled must be True, False or None, got {enabled!r}")
    _OVERRIDE = enabled


def progress_enabled(enabled=None):
    """Whether a bar would be shown now (see the module docstring for the order)."""
    if enabled is not None:
        return bool(enabled)
    if _OVERRIDE is not None:
        return _OVERRIDE
    env = os.environ.get("MOMEX_PROGRESS", "").strip()
    if env in ("0", "1"):
        return env == "1"
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):     # closed or replaced stream
        return False


def progress(iterable=None, *, total=None, desc=None, unit="it", enabled=None, **kwargs):
    """A tqdm bar over ``iterable`` (or a manual one with ``total``), off when not a terminal.

    Parameters
    ----------
    iterable : iterable, optional
    total : int or float, optional
        Number of steps (or simulated seconds, with ``unit="s"``) for a manual bar
        updated with ``bar.update(k)``.
    desc : str, optional
        Label in front of the bar.
    unit : str
    enabled : bool, optional
        Override the automatic choice.
    **kwargs
        Passed to :class:`tqdm.tqdm`.

    Returns
    -------
    tqdm.tqdm
        Iterate over it, or use it as a context manager and call ``update``; disabled
        bars cost nothing and print nothing.
    """
    from tqdm.auto import tqdm

    kwargs.setdefault("leave", False)
    kwargs.setdefault("dynamic_ncols", True)
    return tqdm(iterable, total=total, desc=desc, unit=unit,
                disable=not progress_enabled(enabled), file=sys.stderr, **kwargs)
