"""What a certificate may contain: a strict schema, checked before any arithmetic.

:func:`parse_claim` turns the JSON form of a certificate (a file, or
:meth:`~momex_opt.certify.Certificate.to_dict` of one in memory) into a :class:`Claim`
of typed numpy arrays, or raises :class:`~momex_opt.exceptions.CertificateError`
naming the field, the value and the rule. Nothing here decides stability; it makes
sure that what :meth:`~momex_opt.certify.Certificate.verify` checks is what the file
says, and that the file says nothing the checks do not cover:

* every key is known and every required key present (a renamed key is refused, not
  skipped); numbers are JSON numbers (no strings, no booleans, no NaN or Infinity,
  integers of at most :data:`MAX_INT_DIGITS` digits); duplicate keys are refused;
* ``problem`` is ``null`` (users' own matrices: the claim is about the stored matrices
  alone), one formation, or ``{"vertices": [formation, ...]}`` with at least one
  formation; a formation is rebuilt as an :class:`~momex_opt.formation.Equilibrium`
  on an Earth orbit (its radius, mean motion and exchange rate must agree);
* the sizes are checked before anything large is built (:data:`MAX_DENSE_STATES`,
  :data:`MAX_MODAL_SATS`; the caller may raise them). The modal check is O(N) in
  memory (:mod:`.spectrum`), so its limit bounds time: O(L^2) per chain of L.

See ``docs/certificate_format.md`` for every field.
"""

from dataclasses import dataclass
import json
import math

import numpy as np

from .._validate import _short
from ..constants import MU_EARTH, R_EARTH
from ..exceptions import CertificateError, MomexError
from ..formation import Equilibrium
from ..linear import ALONG_TRACK_VARIANTS
from ..orbit import Orbit

FORMAT = "momex_opt.certificate/2"
#: earlier formats: refused (their files were checked by rules that accepted forgeries)
OLD_FORMATS = ("momex_opt.certificate/1",)
KINDS = ("exponential", "lyapunov")
FORMS = ("dense", "modal")
#: cvxpy's status vocabulary (cvxpy.settings), plus the statuses of momex_opt's own checks.
STATUSES = ("optimal", "optimal_inaccurate", "infeasible", "infeasible_inaccurate",
            "unbounded", "unbounded_inaccurate", "solver_error", "user_limit",
            "not_certifiable", "verify_failed")
#: default size limits (dense: states of the checked matrices; modal: satellites)
MAX_DENSE_STATES = 2000
MAX_MODAL_SATS = 100_000
#: dense vertices: at most this many, and at most this many entries of A and B in all
#: (vertices x (m^2 + m k)), checked from P's and K's shapes before a vertex is built
MAX_VERTICES = 1000
MAX_VERTEX_ENTRIES = 20_000_000
MAX_INT_DIGITS = 15
#: deepest nesting of objects and lists accepted in a field (stats, margins, problem,
#: ...); the deepest genuine field (stats) is 3 levels. Deeper input would exhaust
#: Python's recursion limit in copying or hashing it.
MAX_NESTING = 32
#: largest orbit radius of a formation, m: about Earth's Hill-sphere radius (1.5e9 m)
MAX_ORBIT_RADIUS = 1.5e9
#: relative agreement of the stored mean motion and exchange rate with the radius
ORBIT_RTOL = 1e-13
TOP_KEYS = ("format", "kind", "form", "decay_rate", "P", "K", "models", "modal", "scaling",
            "gains", "model_hash", "problem", "solver", "status", "message", "iterations",
            "solve_time", "success", "spectral_abscissa", "margins", "stats")
FORMATION_KEYS = ("nsats", "orbit_radius_m", "mean_motion_rad_s",
                  "exchange_rate_uN_per_kg_per_m", "masses_kg", "positions_m", "links",
                  "alpha_N")
GAIN_STRUCTURES = ("full", "decentralized")


# ------------------------------------------------------------------ JSON text
def _refuse_duplicates(pairs):
    out = {}
    for k, v in pairs:
        if k in out:
            raise CertificateError(f"duplicate key {k!r}: JSON readers disagree on which "
                                   f"value counts, refused")
        out[k] = v
    return out


def _refuse_constant(name):
    raise CertificateError(f"{name} in the file: certificates hold finite JSON numbers only")


def _parse_float(text):
    v = float(text)
    if not math.isfinite(v):
        raise CertificateError(f"number {text[:40]} overflows a double: refused")
    return v


def _parse_int(text):
    if len(text.lstrip("-")) > MAX_INT_DIGITS:
        raise CertificateError(f"integer with {len(text.lstrip('-'))} digits: at most "
                               f"{MAX_INT_DIGITS} are accepted")
    return int(text)


def loads(raw, source="certificate"):
    """Parse certificate JSON (bytes or str) strictly; return the top-level dict.

    Raises
    ------
    CertificateError
        Not UTF-8, not JSON, nested too deeply, duplicate keys, NaN/Infinity, a number
        that overflows, an integer longer than :data:`MAX_INT_DIGITS`, or not an object.
    """
    try:
        text = raw.decode("utf-8") if isinstance(raw, bytes) else raw
    except UnicodeDecodeError as e:
        raise CertificateError(f"{source}: not UTF-8 text ({e})") from None
    try:
        data = json.loads(text, object_pairs_hook=_refuse_duplicates,
                          parse_constant=_refuse_constant, parse_float=_parse_float,
                          parse_int=_parse_int)
    except json.JSONDecodeError as e:
        raise CertificateError(f"{source}: not valid JSON: {e}") from None
    except RecursionError:
        raise CertificateError(f"{source}: JSON nested too deeply") from None
    except CertificateError as e:
        raise CertificateError(f"{source}: {e}") from None
    if not isinstance(data, dict):
        raise CertificateError(f"{source}: not a certificate (a JSON object expected)")
    return data


def check_depth(x, name, limit=MAX_NESTING):
    """Refuse dicts and lists nested more than ``limit`` levels (iterative: no recursion).

    numpy arrays are leaves (their shape is checked where they are read).
    """
    stack = [(x, 1)]
    while stack:
        o, depth = stack.pop()
        if isinstance(o, dict):
            items = o.values()
        elif isinstance(o, (list, tuple)):
            items = o
        else:
            continue
        if depth > limit:
            raise CertificateError(f"{name}: nested more than {limit} levels deep (objects "
                                   f"and lists): refused")
        stack.extend((v, depth + 1) for v in items if isinstance(v, (dict, list, tuple)))


# ------------------------------------------------------------------ typed leaves
def is_number(x):
    """True for a JSON number: int or float, not bool (numpy scalars as in memory)."""
    return type(x) in (int, float) or isinstance(x, (np.floating, np.integer))


def number(x, name, lo=-math.inf, hi=math.inf, lo_open=False):
    """A finite number in [lo, hi] (``(lo, hi]`` with ``lo_open``), as float."""
    if not is_number(x):
        raise CertificateError(f"{name} = {_show(x)}: must be a JSON number")
    try:
        v = float(x)
    except OverflowError:
        raise CertificateError(f"{name} = {_show(x)}: too large for a double") from None
    if not math.isfinite(v) or v < lo or v > hi or (lo_open and v == lo):
        rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]"
        raise CertificateError(f"{name} = {_show(x)}: must be finite and in {rng}")
    return v


def integer(x, name, lo, hi):
    """An int (not bool) in [lo, hi]."""
    if not (type(x) is int or isinstance(x, np.integer)) or not lo <= x <= hi:
        raise CertificateError(f"{name} = {_show(x)}: must be an integer in [{lo}, {hi}]")
    return int(x)


def string(x, name, choices=None):
    """A str, one of ``choices`` if given."""
    if not isinstance(x, str) or (choices is not None and x not in choices):
        rule = f"one of {tuple(choices)}" if choices is not None else "a string"
        raise CertificateError(f"{name} = {_show(x)}: must be {rule}")
    return x


def array(x, name, ndim, shape=None):
    """Nested lists of JSON numbers with ``ndim`` dimensions -> float ndarray.

    ``shape`` entries that are not None must match. An empty list is shape (0,) padded
    with zeros to ``ndim`` dimensions.
    """
    if isinstance(x, np.ndarray):
        x = x.tolist()
    if not isinstance(x, list):
        raise CertificateError(f"{name} = {_show(x)}: must be a list of numbers "
                               f"({ndim}-dimensional)")
    if not x:
        a = np.zeros((0,) * ndim)
    else:
        try:
            obj = np.array(x, dtype=object)
        except (ValueError, RecursionError):
            obj = None
        if obj is None or obj.ndim != ndim or not all(map(is_number, obj.flat)):
            raise CertificateError(f"{name}: must be a rectangular {ndim}-dimensional list of "
                                   f"JSON numbers (no strings, booleans, null or ragged rows)")
        try:
            a = obj.astype(float)
        except OverflowError:
            raise CertificateError(f"{name}: an integer too large for a double") from None
    if not np.all(np.isfinite(a)):
        raise CertificateError(f"{name} has non-finite entries")
    if shape is not None and any(s is not None and s != t for s, t in zip(shape, a.shape)):
        want = tuple("*" if s is None else s for s in shape)
        raise CertificateError(f"{name} has shape {a.shape}: expected {want}")
    return a


def keys(x, name, required, optional=()):
    """A dict whose keys are ``required`` plus any of ``optional``, nothing else."""
    if not isinstance(x, dict):
        raise CertificateError(f"{name} = {_show(x)}: must be a JSON object")
    missing = [k for k in required if k not in x]
    unknown = sorted(str(k) for k in x if k not in required and k not in optional)
    if missing or unknown:
        raise CertificateError(f"{name}: " + "; ".join(
            ([f"missing keys {missing}"] if missing else [])
            + ([f"unknown keys {unknown} (allowed: {sorted(set(required) | set(optional))})"]
               if unknown else [])))
    return x


def _show(x):
    """``repr(x)`` cut to 60 characters, or a stand-in for an integer too long to print
    (more than 4300 digits, alone or inside a list: repr raises ValueError)."""
    return _short(x, 60)


# ------------------------------------------------------------------ the claim
@dataclass(frozen=True)
class Claim:
    """A certificate's content, typed and size-checked (what verify() checks).

    ``formations`` holds the rebuilt :class:`~momex_opt.formation.Equilibrium` of each
    stored formation (empty when ``problem`` is null).
    """

    kind: str
    form: str
    decay_rate: float
    P: np.ndarray
    K: np.ndarray
    models: tuple
    modal: dict
    t0: float
    d: np.ndarray
    gains: dict
    model_hash: str
    formations: tuple
    status: str
    success: bool
    spectral_abscissa: float


def parse_claim(data, max_dense_states=MAX_DENSE_STATES, max_modal_sats=MAX_MODAL_SATS,
                max_vertices=MAX_VERTICES, max_vertex_entries=MAX_VERTEX_ENTRIES):
    """Check the schema of a certificate's JSON form and return its :class:`Claim`.

    Raises
    ------
    CertificateError
        A missing, unknown or ill-typed field, a size above the limits, a formation
        that is not an equilibrium on an Earth orbit (the field is named).
    """
    fmt = data.get("format")
    if fmt in OLD_FORMATS:
        raise CertificateError(f"format = {fmt!r}: files of this version were accepted by "
                               f"checks that let forgeries through and cannot be re-checked "
                               f"under {FORMAT!r}; issue a new certificate (momex certify)")
    if fmt != FORMAT:
        raise CertificateError(f"format = {_show(fmt)}: expected {FORMAT!r}")
    keys(data, "certificate", TOP_KEYS)
    for name in TOP_KEYS:
        if name not in ("P", "K", "models"):     # arrays: their ndim is checked
            check_depth(data[name], name)
    kind = string(data["kind"], "kind", KINDS)
    form = string(data["form"], "form", FORMS)
    _informational(data)
    if form == "dense":
        P, K, models, modal, t0, d = _dense_parts(data, max_dense_states, max_vertices,
                                                  max_vertex_entries)
        N = None
    else:
        P, K, models, modal, t0, d = _modal_parts(data, max_modal_sats)
        N = P.shape[0]
    formations = _formations(data["problem"], form, len(models), P.shape[0], N)
    return Claim(kind=kind, form=form,
                 decay_rate=number(data["decay_rate"], "decay_rate", 0.0),
                 P=P, K=K, models=models, modal=modal, t0=t0, d=d,
                 gains=_gains(data["gains"], form, K, formations, kind,
                              K.shape[1] // 4 if form == "dense" else P.shape[0]),
                 model_hash=string(data["model_hash"], "model_hash"),
                 formations=formations, status=string(data["status"], "status", STATUSES),
                 success=_bool(data["success"], "success"),
                 spectral_abscissa=(None if data["spectral_abscissa"] is None else
                                    number(data["spectral_abscissa"], "spectral_abscissa")))


def _bool(x, name):
    if type(x) is not bool and not isinstance(x, np.bool_):
        raise CertificateError(f"{name} = {_show(x)}: must be true or false")
    return bool(x)


def _informational(data):
    """Fields that describe the solve and are not part of the claim: types only."""
    for name in ("solver", "message"):
        if data[name] is not None:
            string(data[name], name)
    if data["iterations"] is not None:
        integer(data["iterations"], "iterations", 0, 10**12)
    if data["solve_time"] is not None:
        number(data["solve_time"], "solve_time", 0.0)
    for name in ("margins", "stats"):
        if not isinstance(data[name], dict):
            raise CertificateError(f"{name} = {_show(data[name])}: must be a JSON object")


def _dense_parts(data, max_states, max_vertices=MAX_VERTICES,
                 max_entries=MAX_VERTEX_ENTRIES):
    if data["modal"] not in ({}, None):
        raise CertificateError("modal: a dense certificate carries no modal data (must be {})")
    models = data["models"]
    if not isinstance(models, list) or not models:
        raise CertificateError(f"models = {_show(models)}: a dense certificate needs a "
                               f"non-empty list of vertices {{'A', 'B'}}")
    P = array(data["P"], "P", 2)
    m = P.shape[0]
    if m > max_states:
        raise CertificateError(f"P has {m} states: above the limit of {max_states} dense "
                               f"states (raise max_dense_states to check it)")
    if P.shape != (m, m) or m == 0:
        raise CertificateError(f"P has shape {P.shape}: must be square and non-empty")
    K = array(data["K"], "K", 2, (None, m))
    nv = len(models)
    if nv > max_vertices:
        raise CertificateError(f"models has {nv} vertices: above the limit of {max_vertices} "
                               f"(raise max_vertices to check it)")
    entries = nv * m * (m + K.shape[0])
    if entries > max_entries:
        raise CertificateError(f"models: {nv} vertices of {m} states and {K.shape[0]} inputs "
                               f"are {entries} entries of A and B, above the limit of "
                               f"{max_entries} (raise max_vertex_entries to check them)")
    out = []
    for k, v in enumerate(models):
        keys(v, f"models[{k}]", ("A", "B"))
        out.append((array(v["A"], f"models[{k}].A", 2, (m, m)),
                    array(v["B"], f"models[{k}].B", 2, (m, K.shape[0]))))
    sc = keys(data["scaling"], "scaling", ("t0", "d"), ("su",))
    t0 = number(sc["t0"], "scaling.t0", 0.0, lo_open=True)
    d = array(sc["d"], "scaling.d", 1, (m,))
    if not np.all(d > 0):
        raise CertificateError(f"scaling.d must be {m} positive finite numbers")
    if "su" in sc:
        number(sc["su"], "scaling.su", 0.0, lo_open=True)
    return P, K, tuple(out), {}, t0, d


def _modal_parts(data, max_sats):
    if data["models"] not in ([], None):
        raise CertificateError("models: a modal certificate carries no dense models "
                               "(must be [])")
    md = keys(data["modal"], "modal", ("masses", "links", "stiffness", "n"), ("eigenvalues",))
    masses = array(md["masses"], "modal.masses", 1)
    N = masses.size
    if N > max_sats:
        raise CertificateError(f"modal.masses has {N} satellites: above the limit of "
                               f"{max_sats} (raise max_modal_sats to check it)")
    if N == 0 or not np.all(masses > 0):
        raise CertificateError("modal.masses: one positive mass per satellite is needed")
    n = number(md["n"], "modal.n", 1e-12, 1.0)
    links = _links(md["links"], "modal.links", N)
    w = array(md["stiffness"], "modal.stiffness", 1, (links.shape[0],))
    if np.any(w < 0):
        raise CertificateError("modal.stiffness: one finite stiffness alpha/d >= 0 per link "
                               "is needed")
    lam = None
    if "eigenvalues" in md:
        lam = array(md["eigenvalues"], "modal.eigenvalues", 1, (N,))
        if np.any(np.diff(lam) < 0):
            raise CertificateError("modal.eigenvalues: must be ascending (one per block)")
    P = array(data["P"], "P", 3, (N, 4, 4))
    K = array(data["K"], "K", 2, (2, 4))
    sc = keys(data["scaling"], "scaling", ("t0",))
    t0 = number(sc["t0"], "scaling.t0", 0.0, lo_open=True)
    if abs(t0 * n - 1.0) > 1e-12:
        raise CertificateError(f"scaling.t0 = {t0}: modal certificates use t0 = 1/n")
    return P, K, (), {"masses": masses, "links": links, "stiffness": w, "n": n,
                      "eigenvalues": lam}, t0, None


def _links(x, name, N):
    if isinstance(x, np.ndarray):
        x = x.tolist()
    if isinstance(x, list) and x and not all(isinstance(r, list) for r in x):
        raise CertificateError(f"{name}: must be a list of [i, j] pairs")
    flat = [v for r in (x if isinstance(x, list) else []) for v in r]
    if not all(type(v) is int or isinstance(v, np.integer) for v in flat):
        raise CertificateError(f"{name}: links must be pairs of distinct satellite indices "
                               f"0..{N - 1} (JSON integers)")
    lk = array(x, name, 2, (None, 2)) if x else np.zeros((0, 2))
    if np.any(lk < 0) or np.any(lk >= N) or np.any(lk[:, 0] == lk[:, 1]):
        raise CertificateError(f"{name}: links must be pairs of distinct satellite indices "
                               f"0..{N - 1}")
    return lk.astype(int)


# ------------------------------------------------------------------ problem
def _formations(problem, form, nmodels, size, nsats_modal):
    """The stored formations rebuilt as Equilibria (sizes checked first)."""
    if problem is None:
        return ()
    if not isinstance(problem, dict):
        raise CertificateError(f"problem = {_show(problem)}: must be null, a formation or "
                               f"{{'vertices': [formation, ...]}}")
    if "vertices" in problem:
        keys(problem, "problem", ("vertices",))
        items = problem["vertices"]
        if not isinstance(items, list) or not items:
            raise CertificateError(f"problem.vertices = {_show(items)}: must be a non-empty "
                                   f"list of formations")
        names = [f"problem.vertices[{k}]" for k in range(len(items))]
    else:
        items, names = [problem], ["problem"]
    if form == "modal" and len(items) != 1:
        raise CertificateError("problem: a modal certificate is for one formation")
    if form == "dense" and len(items) != nmodels:
        raise CertificateError(f"problem: {len(items)} formations stored for {nmodels} models")
    out = []
    for q, name in zip(items, names):
        keys(q, name, FORMATION_KEYS, ("name",))
        nsats = integer(q["nsats"], f"{name}.nsats", 1, 10**9)
        want = nsats if form == "modal" else 4 * nsats
        have = nsats_modal if form == "modal" else size
        if want != have:
            raise CertificateError(f"{name}.nsats = {nsats}: the certificate has "
                                   f"{have} {'satellites' if form == 'modal' else 'states'}")
        out.append(_equilibrium(q, name, nsats))
    return tuple(out)


def _equilibrium(q, name, N):
    if "name" in q:
        string(q["name"], f"{name}.name")
    r = number(q["orbit_radius_m"], f"{name}.orbit_radius_m", R_EARTH, MAX_ORBIT_RADIUS,
               lo_open=True)
    orbit = Orbit(radius=r)              # mu is Earth's: the problem files' orbits
    n = number(q["mean_motion_rad_s"], f"{name}.mean_motion_rad_s", 0.0, lo_open=True)
    if abs(n - orbit.n) > ORBIT_RTOL * orbit.n:
        raise CertificateError(f"{name}.mean_motion_rad_s = {n!r}: an Earth orbit of radius "
                               f"{r!r} m has n = {orbit.n!r} rad/s (mu = {MU_EARTH:g})")
    x = number(q["exchange_rate_uN_per_kg_per_m"], f"{name}.exchange_rate_uN_per_kg_per_m")
    if abs(x - orbit.exchange_rate * 1e6) > ORBIT_RTOL * orbit.exchange_rate * 1e6:
        raise CertificateError(f"{name}.exchange_rate_uN_per_kg_per_m = {x!r}: must be n^2 "
                               f"= {orbit.exchange_rate * 1e6!r} uN/kg/m")
    masses = array(q["masses_kg"], f"{name}.masses_kg", 1, (N,))
    positions = array(q["positions_m"], f"{name}.positions_m", 2, (N, 3))
    links = _links(q["links"], f"{name}.links", N)
    alpha = array(q["alpha_N"], f"{name}.alpha_N", 1, (links.shape[0],))
    try:
        return Equilibrium(masses=masses, positions=positions, links=links, alpha=alpha,
                           orbit=orbit)
    except (MomexError, ValueError, ArithmeticError) as e:
        raise CertificateError(f"{name}: not an equilibrium: {e}") from None


# ------------------------------------------------------------------ gains
def _gains(g, form, K, formations, kind, N):
    """``{"type": "matrix"[, "structure"]}`` or ``{"type": "pd", kp, kd, along_track
    [, chains, masses]}`` with one kp and kd per satellite."""
    if not isinstance(g, dict) or "type" not in g:
        raise CertificateError(f"gains = {_show(g)}: must be an object with type 'pd' or "
                               f"'matrix'")
    typ = string(g["type"], "gains.type", ("pd", "matrix"))
    if typ == "matrix":
        keys(g, "gains", ("type",), ("structure",))
        if "structure" in g:
            string(g["structure"], "gains.structure", GAIN_STRUCTURES)
            if g["structure"] == "decentralized" and (form != "dense" or K.shape[1] % 4
                                                     or K.shape[0] * 2 != K.shape[1]):
                raise CertificateError("gains.structure = 'decentralized' needs a dense "
                                       "(2N, 4N) gain of a formation")
        return dict(g)
    keys(g, "gains", ("type", "kp", "kd", "along_track"), ("chains", "masses"))
    if form == "dense" and K.shape != (2 * N, 4 * N):
        raise CertificateError(f"gains.type = 'pd': K has shape {K.shape}, not (2N, 4N)")
    kp = array(g["kp"], "gains.kp", 1)
    if kp.size != N:
        raise CertificateError(f"gains.kp has {kp.size} values: one per satellite ({N})")
    kd = array(g["kd"], "gains.kd", 1, (N,))
    at = string(g["along_track"], "gains.along_track", ALONG_TRACK_VARIANTS)
    out = {"type": "pd", "kp": kp, "kd": kd, "along_track": at, "chains": None, "masses": None}
    if at == "absolute":
        if g.get("chains") is not None or g.get("masses") is not None:
            raise CertificateError("gains: chains and masses belong to along_track = "
                                   "'relative' only")
        return out
    return {**out, **_relative(g, form, formations, kind, N)}


def _relative(g, form, formations, kind, N):
    """The relative along-track law: its fields are checked (the formation's own chains
    and masses), then it is refused under either kind, each with its reason."""
    if form == "modal":
        raise CertificateError("gains.along_track = 'relative': modal certificates are for "
                               "the absolute law (one block per satellite) only")
    if kind == "exponential":
        raise CertificateError("gains.along_track = 'relative' has an exact zero eigenvalue "
                               "(each chain's along-track drift): no decay rate holds")
    if len(formations) != 1:
        raise CertificateError("gains.along_track = 'relative' needs the formation (problem) "
                               "whose chains it acts on")
    eq = formations[0]
    chains = g.get("chains")
    if not isinstance(chains, list) or not all(isinstance(c, list) for c in chains) \
            or not all(type(i) is int for c in chains for i in c):
        raise CertificateError(f"gains.chains = {_show(chains)}: must be lists of satellite "
                               f"indices")
    want = sorted(sorted(int(i) for i in c) for c in eq.chains())
    if sorted(sorted(c) for c in chains) != want:
        raise CertificateError(f"gains.chains = {_show(chains)}: must be the formation's "
                               f"chains {_show(want)}")
    masses = array(g.get("masses"), "gains.masses", 1, (N,))
    if not np.array_equal(masses, eq.masses):
        raise CertificateError("gains.masses: must be the formation's masses_kg")
    # certify() refuses the law; verify agrees (after the field checks above, so that a
    # malformed file is refused by its field): the drift is a defective (Jordan) zero
    # eigenvalue, positions grow linearly in time, so no Lyapunov claim holds either
    raise CertificateError("gains.along_track = 'relative': each chain's along-track drift "
                           "is a defective (Jordan) zero eigenvalue, trajectories are not "
                           "bounded: no Lyapunov certificate holds (certify refuses this law)")
