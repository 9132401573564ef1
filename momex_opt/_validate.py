"""Input checks shared by the user-facing constructors (internal).

Each helper raises a :mod:`momex_opt.exceptions` error that names the field, the
value and the rule, so that bad input never reaches numpy or a solver.
"""

import math
import numbers
import operator

import numpy as np

from .exceptions import DimensionError, InputError


def integer_value(value):
    """``value`` as a Python ``int`` if it is an integer (``int`` or a numpy integer),
    else None. Bools (also ``np.bool_``) and ``np.timedelta64`` (which numpy makes a
    subclass of ``np.signedinteger``) are not integers here. The value is read once,
    through ``operator.index``, so that the number checked is the number stored."""
    if isinstance(value, (bool, np.bool_, np.timedelta64)) or not isinstance(
            value, (int, np.integer)):
        return None
    try:
        out = operator.index(value)
    except Exception:        # a hostile __index__
        return None
    return out if type(out) is int else None


class _Unprintable:
    """Stands in for a value whose ``repr`` raises (``Fraction(10**5000, 3)``)."""

    def __init__(self, value):
        self.text = f"<a {type(value).__name__} that cannot be printed>"

    def __repr__(self):
        return self.text

    __str__ = __repr__

    def __format__(self, spec):
        return self.text


class _Huge:
    """Stands in for an integer too long to print (Python refuses ``str`` of more than
    4300 digits with a ValueError, which would replace the InputError being built)."""

    def __init__(self, value):
        value = int(value)
        self.text = (f"<{'a negative' if value < 0 else 'an'} integer of "
                     f"{value.bit_length()} bits>")

    def __repr__(self):
        return self.text

    __str__ = __repr__

    def __format__(self, spec):
        return self.text


def shown(value):
    """``value`` for an error message: itself (so that ``f"{shown(v)!r}"`` and format
    specs print as before), or a stand-in naming its size for an integer of more than
    200 bits (about 60 digits), which could not be printed past 4300 digits, and whose
    ``:g`` format would overflow a float."""
    if isinstance(value, (int, np.integer)) and not isinstance(value, (bool, np.bool_)):
        try:
            if int(value).bit_length() > 200:
                return _Huge(value)
        except Exception:
            return value
        return value
    if isinstance(value, (float, str, bool, type(None), np.floating, np.bool_)):
        return value
    try:
        repr(value)             # a Fraction of a 5000-digit int, a hostile __repr__
    except Exception:
        return _Unprintable(value)
    return value


def options_dict(options, what, field="solver_options"):
    """``options`` as a new dict (``{}`` for None) if it is a dict with str keys, else
    the InputError naming ``field``; ``what`` names the settings (e.g. "OSQP settings")."""
    if options is None:
        return {}
    if not (isinstance(options, dict) and all(isinstance(k, str) for k in options)):
        raise InputError(f"{field} = {_short(options)}: must be a dict of {what}", field=field)
    return dict(options)


def _refuse_non_numbers(name, value):
    """Booleans, strings and complex numbers are not real numbers: refuse, never coerce.

    ``numpy.array(["1e-3"], dtype=float)`` parses strings and ``True`` becomes 1.0, so a
    mistyped value would silently become a number (masses ``[True, True]`` = 1 kg each).
    """
    raw = value if isinstance(value, np.ndarray) else None
    if raw is None:
        try:
            raw = np.asarray(value)
        except (TypeError, ValueError, OverflowError):
            return       # ragged or otherwise unconvertible: the float conversion reports it
    kind = raw.dtype.kind
    items = raw.ravel() if kind == "O" and raw.size <= 100_000 else ()
    if kind == "b" or any(isinstance(v, (bool, np.bool_)) for v in items):
        raise InputError(f"{name} = {_short(value)}: must be real numbers, not booleans",
                         field=name)
    if kind in "USV" or any(isinstance(v, (str, bytes)) for v in items):
        raise InputError(f"{name} = {_short(value)}: must be numbers, not strings", field=name)
    if kind == "c" or any(isinstance(v, complex) for v in items):
        raise InputError(f"{name} = {_short(value)}: must be real, not complex", field=name)


def _short(value, limit=60):
    if isinstance(value, int) and value.bit_length() > 200:
        return repr(_Huge(value))          # repr fails beyond 4300 digits
    try:
        text = repr(value)
    except ValueError:
        return f"<a {type(value).__name__}>"
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _float_array(name, value, what):
    """``value`` as a new float ndarray; refuses non-numbers (:func:`_refuse_non_numbers`)."""
    _refuse_non_numbers(name, value)
    try:
        return np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name} = {_short(value)}: must be {what}", field=name) from None


def boolean(name, value):
    """Return ``value`` as a bool if it is one (``numpy.bool_`` too), else raise.

    ``simulate(j2="no")`` must not run with J2 because a non-empty string is truthy.
    """
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(f"{name} = {_short(value)}: must be True or False", field=name)
    return bool(value)


def real_scalar(name, value, *, positive=False, nonnegative=False):
    """Return ``value`` as a finite float, or raise :class:`InputError`."""
    if isinstance(value, (bool, np.bool_)):
        raise InputError(f"{name} = {value!r}: must be a real number, not a boolean", field=name)
    if not isinstance(value, numbers.Real):
        arr = _float_array(name, value, "a real number")
        if arr.ndim != 0:
            raise DimensionError(
                f"{name} has shape {arr.shape}: must be a scalar", field=name)
        value = float(arr)
    try:
        value = float(value)
    except OverflowError:
        raise InputError(f"{name} = {_short(value)}: too large for a float (must be finite)",
                         field=name) from None
    if not math.isfinite(value):
        raise InputError(f"{name} = {value}: must be finite", field=name)
    if positive and not value > 0:
        raise InputError(f"{name} = {value}: must be > 0", field=name)
    if nonnegative and not value >= 0:
        raise InputError(f"{name} = {value}: must be >= 0", field=name)
    return value


def real_array(name, value, *, shape=None, ndim=None, positive=False, nonnegative=False):
    """Return ``value`` as a finite float ndarray (a copy) after checking it.

    ``shape`` may contain ``None`` for a free dimension. Booleans, strings and complex
    numbers are refused, not coerced.
    """
    arr = _float_array(name, value, "an array of real numbers")
    if ndim is not None and arr.ndim != ndim:
        raise DimensionError(f"{name} has shape {arr.shape}: expected {ndim} dimension(s)"
                             + (f" with shape {_fmt_shape(shape)}" if shape else ""), field=name)
    if shape is not None:
        if arr.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, arr.shape)):
            raise DimensionError(
                f"{name} has shape {arr.shape}: expected {_fmt_shape(shape)}", field=name)
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise InputError(f"{_at(name, idx)} = {arr[idx]}: must be finite", field=name)
    if positive and (arr <= 0).any():
        idx = tuple(int(i) for i in np.argwhere(arr <= 0)[0])
        raise InputError(f"{_at(name, idx)} = {arr[idx]}: must be > 0", field=name)
    if nonnegative and (arr < 0).any():
        idx = tuple(int(i) for i in np.argwhere(arr < 0)[0])
        raise InputError(f"{_at(name, idx)} = {arr[idx]}: must be >= 0", field=name)
    return arr


def gain(name, value, nsats, *, nonnegative=False):
    """A gain given as a scalar (uniform) or one value per satellite, shape (nsats,)."""
    arr = real_array(name, value, nonnegative=nonnegative)
    if arr.ndim == 0:
        return np.full(nsats, float(arr))
    if arr.shape != (nsats,):
        raise DimensionError(
            f"{name} has shape {arr.shape}: expected a scalar or shape ({nsats},), one per satellite",
            field=name)
    return arr


def _at(name, idx):
    """``name[i, j]`` for an element, plain ``name`` for a scalar."""
    return f"{name}{list(idx)}" if idx else name


def _fmt_shape(shape):
    return "(" + ", ".join("N" if s is None else str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
