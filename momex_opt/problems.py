"""Problem files: declarative, sourced TOML descriptions of formations and studies.

One function, :func:`load_problem`, reads and validates a file. Every key is checked:
an unknown key, a missing field or a value of the wrong kind raises
:class:`~momex_opt.exceptions.ProblemFileError` naming the file and the dotted field
before anything is computed. Units are SI, except gains given as ``kp_n2`` (units of
n^2, as the paper quotes them), converted here and nowhere else.

Layout
------
::

    source = "Sec. V, Eq. (45)"      # required: where in the paper it comes from
    title = "..."                    # optional

    [orbit]                          # exactly one of radius / altitude, m
    radius = 6800e3

    [formation]
    kind = "chain"                   # chain | positions | pairs | pairs_circle | pairs_random | chains
    ...                              # fields of that kind, see FORMATION_FIELDS

    [perturbation]                   # optional, Eq. (46)
    offsets = [[dx, dy, dz, dvx, dvy, dvz], ...]   # m and m/s, one row per satellite

    [control]                        # optional
    kp_n2 = [4.01, 3.99]             # or kp = [...] in 1/s^2
    kd = 0.0                         # 1/s
    along_track = "absolute"

    [reconfiguration]                # optional, Sec. IV / Fig. 10
    z1_final = 20.0                  # m
    damping = 0.5                    # K_D
    start_orbits = 1.0

    [controller]                     # optional, what ``momex simulate`` flies
    kind = "pd"                      # pd | none | mpc (missing table: pd from [control])
    kp_n2 = 4.01                     # pd: one gain or one per satellite (or kp, 1/s^2);
    kd_n = 0.0                       #     kd_n in units of n (or kd, 1/s); default [control]
    max_thrust = 3e-5                # pd: thruster saturation (norm), m/s^2; default none
    # mpc: dt = 60.0 (s), horizon = 20, cost = "quadratic" | "l1", thrust_max = 3e-5
    # (m/s^2), thrust_norm = "euclidean" | "axis", deadband = 1.0 (m), terminal = "lqr" |
    # "none", fallback = "shift" | "lqr" | "raise", alpha_control = false; see CONTROLLER_FIELDS

Every key, its unit and its default are listed in ``docs/problem_files.md`` (checked
against :data:`TOP_FIELDS` ... :data:`CONTROLLER_FIELDS`, :data:`DEFAULTS` and
:data:`DEFAULT_RULES` by ``tests/test_problem_schema_doc.py``). The paper's files ship
with the package (:func:`default_problems_dir`).
"""

from dataclasses import dataclass
import math
from pathlib import Path
import tomllib

import numpy as np

from ._validate import boolean, integer_value, shown
from .exceptions import InputError, ProblemFileError
from .formation import (chain_equilibrium, chain_equilibrium_from_positions,
                        combine_equilibria, dispersed_pairs, solve_equilibrium)
from .linear import ALONG_TRACK_VARIANTS
from .mpc.controller import COSTS, FALLBACKS, MAX_HORIZON, TERMINALS, THRUST_NORMS
from .orbit import Orbit

# field name -> (required, kind) ; kinds: float, int, str, floats, floats2, ints2, tables
TOP_FIELDS = {"source": (True, "str"), "title": (False, "str"), "orbit": (True, "table"),
              "formation": (True, "table"), "perturbation": (False, "table"),
              "control": (False, "table"), "reconfiguration": (False, "table")}
ORBIT_FIELDS = {"radius": (False, "float"), "altitude": (False, "float")}
FORMATION_FIELDS = {
    "chain": {"masses": (True, "floats"), "separations": (False, "floats"),
              "z": (False, "floats"), "y": (False, "float")},
    "positions": {"masses": (True, "floats"), "positions": (True, "floats2"),
                  "links": (True, "ints2"), "clearance": (False, "float")},
    "pairs": {"y": (True, "floats"), "z_upper": (True, "floats"), "z_lower": (True, "floats"),
              "masses_upper": (True, "floats_or_float"),
              "masses_lower": (False, "floats_or_float")},
    "pairs_circle": {"radii": (True, "floats"), "counts": (True, "ints"),
                     "masses_upper": (True, "float")},
    "pairs_random": {"count": (True, "int"), "seed": (True, "int"), "y_range": (True, "floats"),
                     "z_upper_range": (True, "floats"), "z_lower_range": (True, "floats"),
                     "masses_upper": (True, "float")},
    "chains": {"chains": (True, "tables")},
}
CHAIN_TABLE_FIELDS = {"masses": (True, "floats"), "separations": (True, "floats"),
                      "y": (True, "float")}
PERTURBATION_FIELDS = {"offsets": (True, "floats2")}
CONTROL_FIELDS = {"kp_n2": (False, "floats"), "kp": (False, "floats"), "kd": (False, "float"),
                  "along_track": (False, "str")}
RECONFIG_FIELDS = {"z1_final": (True, "float"), "damping": (True, "float"),
                   "start_orbits": (False, "float")}
TOP_FIELDS["controller"] = (False, "table")
#: Keys of the ``[controller]`` table for each ``kind`` (besides ``kind``); units SI,
#: gains also in units of n (``kp_n2``, ``kd_n``). ``alpha_control`` is a boolean.
CONTROLLER_FIELDS = {
    "none": {},
    "pd": {"kp_n2": (False, "floats_or_float"), "kp": (False, "floats_or_float"),
           "kd_n": (False, "float"), "kd": (False, "float"), "max_thrust": (False, "float")},
    "mpc": {"dt": (False, "float"), "horizon": (False, "int"), "cost": (False, "str"),
            "thrust_max": (False, "float"), "thrust_norm": (False, "str"),
            "deadband": (False, "float"), "terminal": (False, "str"),
            "fallback": (False, "str"), "alpha_control": (False, "bool")},
}
#: Settings of ``kind = "mpc"`` when the table leaves them out (those of docs/mpc.md's
#: comparison with the paper's PD: dt 60 s, H = 20, Euclidean bound 3e-5 m/s^2).
MPC_DEFAULTS = {"dt": 60.0, "horizon": 20, "cost": "quadratic", "thrust_max": 3e-5,
                "thrust_norm": "euclidean", "deadband": None, "terminal": "lqr",
                "fallback": "shift", "alpha_control": False}
_MPC_CHOICES = {"cost": COSTS, "thrust_norm": THRUST_NORMS, "terminal": TERMINALS,
                "fallback": FALLBACKS}

#: Values the loader uses for optional keys left out, by dotted key (``formation.<kind>.``
#: for the keys of one formation kind, ``controller.mpc.`` for :data:`MPC_DEFAULTS`).
DEFAULTS = {
    "formation.chain.y": 0.0, "formation.positions.clearance": 0.0,
    "control.kd": 0.0, "control.along_track": "absolute",
    "reconfiguration.start_orbits": 0.0,
    **{f"controller.mpc.{k}": v for k, v in MPC_DEFAULTS.items() if v is not None},
}
#: Optional keys whose default is not one value but a rule (the text is the page's).
DEFAULT_RULES = {
    "title": "the file stem",
    "formation.pairs.masses_lower": "from Eq. (9): -masses_upper z_upper / z_lower",
    "control.kp_n2": "no gains to study", "control.kp": "no gains to study",
    "controller.pd.kp_n2": "[control] kp (one gain, or one per satellite)",
    "controller.pd.kp": "[control] kp (one gain, or one per satellite)",
    "controller.pd.kd_n": "[control] kd", "controller.pd.kd": "[control] kd",
    "controller.pd.max_thrust": "no saturation",
    "controller.mpc.deadband": "no deadband",
}


@dataclass(frozen=True, eq=False)
class Problem:
    """A loaded, validated problem file.

    Attributes
    ----------
    name : str
        File stem.
    path : pathlib.Path
    source : str
        Where in the paper the case comes from.
    title : str
    orbit : Orbit
    equilibrium : Equilibrium
    perturbation : ndarray, shape (N, 6) or None
        Hill-frame initial offsets (m, m/s), Eq. (46).
    kp : tuple of float
        Proportional gains to study, 1/s^2.
    kd : float
        Derivative gain, 1/s.
    along_track : str
    reconfiguration : dict or None
        ``z1_final`` (m), ``damping``, ``start_orbits``.
    controller : dict or None
        The ``[controller]`` table, validated and in SI (:func:`load_controller`);
        None without one (``momex simulate`` then flies PD with the ``[control]`` gains).
    """

    name: str
    path: Path
    source: str
    title: str
    orbit: Orbit
    equilibrium: object
    perturbation: object
    kp: tuple
    kd: float
    along_track: str
    reconfiguration: object
    controller: object = None


def _err(path, field, msg):
    return ProblemFileError(f"{path}: {field}: {msg}", field=field)


def _check_keys(path, where, table, spec):
    if not isinstance(table, dict):
        raise _err(path, where, f"must be a table, got {type(table).__name__}")
    for key in table:
        if key not in spec:
            raise _err(path, f"{where}.{key}" if where else key,
                       f"unknown key; allowed here: {', '.join(sorted(spec))}")
    out = {}
    for key, (required, kind) in spec.items():
        field = f"{where}.{key}" if where else key
        if key not in table:
            if required:
                raise _err(path, field, "missing required field")
            continue
        out[key] = _convert(path, field, table[key], kind)
    return out


#: TOML's integers are 64-bit signed ("an integer that cannot be represented losslessly
#: must be an error", TOML 1.0); Python's tomllib reads any size, so the range is kept here.
TOML_INT_MIN, TOML_INT_MAX = -2**63, 2**63 - 1


def _gain_bound(path, field, values_nd, unit):
    """The certificates' bound on nondimensional gains (``kp / n^2``, ``kd / n``): beyond
    it the closed-loop matrices overflow (kp = 1e308 gave infinite entries and a
    LinAlgError in the stability report)."""
    from .certify.api import MAX_GAIN_ND
    for v in values_nd:
        if not abs(v) <= MAX_GAIN_ND:
            raise _err(path, field, f"{v:g} {unit}: its size must be at most "
                                    f"{MAX_GAIN_ND:g} {unit}")


def _convert(path, field, value, kind):
    def toml_int(v):
        if not TOML_INT_MIN <= v <= TOML_INT_MAX:
            raise _err(path, field, f"{shown(v)} is outside the 64-bit integer range "
                                    f"(-2**63 .. 2**63 - 1) of TOML files and of these "
                                    f"settings")
        return v

    # numpy numbers too: the same tables come from Python (Campaign(controller={...}))
    def num(v):
        if isinstance(v, (bool, np.bool_)) or not isinstance(
                v, (int, float, np.integer, np.floating)):
            raise _err(path, field, f"expected a number, got {shown(v)!r}")
        if isinstance(v, (int, np.integer)):
            toml_int(int(v))
        if not math.isfinite(v):
            raise _err(path, field, f"{v} is not finite")
        return float(v)

    def integer(v):
        if integer_value(v) is None:
            raise _err(path, field, f"expected an integer, got {shown(v)!r}")
        return toml_int(integer_value(v))

    def lst(v):
        if not isinstance(v, list):
            raise _err(path, field, f"expected an array, got {v!r}")
        return v

    if kind == "str":
        if not isinstance(value, str):
            raise _err(path, field, f"expected a string, got {value!r}")
        return value
    if kind == "table":
        if not isinstance(value, dict):
            raise _err(path, field, f"must be a table, got {value!r}")
        return value
    if kind == "tables":
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise _err(path, field, "expected an array of tables ([[...]])")
        return value
    if kind == "float":
        return num(value)
    if kind == "int":
        return integer(value)
    if kind == "floats":
        return [num(v) for v in lst(value)]
    if kind == "ints":
        return [integer(v) for v in lst(value)]
    if kind == "floats_or_float":
        return [num(v) for v in value] if isinstance(value, list) else num(value)
    if kind in ("floats2", "ints2"):
        conv = num if kind == "floats2" else integer
        rows = lst(value)
        return [[conv(v) for v in lst(r)] for r in rows]
    raise AssertionError(kind)  # pragma: no cover


def _formation(path, orbit, spec):
    kinds = FORMATION_FIELDS
    if "kind" not in spec:
        raise _err(path, "formation.kind", f"missing required field; one of {', '.join(kinds)}")
    kind = spec["kind"]
    if kind not in kinds:
        raise _err(path, "formation.kind", f"{kind!r} is not one of {', '.join(kinds)}")
    body = {k: v for k, v in spec.items() if k != "kind"}
    f = _check_keys(path, "formation", body, kinds[kind])
    try:
        if kind == "chain":
            if ("separations" in f) == ("z" in f):
                raise _err(path, "formation.separations",
                           "give exactly one of separations (Eq. 17) or z (Eq. 15)")
            if "z" in f:
                y = f.get("y", DEFAULTS["formation.chain.y"])
                return chain_equilibrium_from_positions(f["masses"], f["z"], orbit, y)
            return chain_equilibrium(f["masses"], f["separations"], orbit,
                                     f.get("y", DEFAULTS["formation.chain.y"]))
        if kind == "positions":
            return solve_equilibrium(f["masses"], f["positions"], f["links"], orbit,
                                     f.get("clearance",
                                           DEFAULTS["formation.positions.clearance"]))
        if kind == "pairs":
            return dispersed_pairs(f["y"], f["z_upper"], f["z_lower"], f["masses_upper"], orbit,
                                   f.get("masses_lower"))
        if kind == "pairs_circle":
            y, zu = circle_pairs(f["radii"], f["counts"])
            return dispersed_pairs(y, zu, -zu, f["masses_upper"], orbit)
        if kind == "pairs_random":
            y, zu, zl = random_pairs(f["count"], f["seed"], f["y_range"], f["z_upper_range"],
                                     f["z_lower_range"])
            return dispersed_pairs(y, zu, zl, f["masses_upper"], orbit)
        if kind == "chains":
            eqs = []
            for k, t in enumerate(f["chains"]):
                c = _check_keys(path, f"formation.chains[{k}]", t, CHAIN_TABLE_FIELDS)
                eqs.append(chain_equilibrium(c["masses"], c["separations"], orbit, c["y"]))
            return combine_equilibria(eqs)
    except ProblemFileError:
        raise
    except InputError as e:
        sub = e.field or "formation"
        raise _err(path, f"formation.{sub}", str(e)) from e
    raise AssertionError(kind)  # pragma: no cover


#: Largest number of satellite pairs a generated formation (pairs_circle, pairs_random)
#: may have; larger files are refused rather than left running.
MAX_PAIRS = 100_000


def circle_pairs(radii, counts):
    """Pairs on concentric circles in the y-z plane (Fig. 2a, 2c).

    Circle k holds ``counts[k]`` pairs at angles theta_j = pi (j + 1/2) / counts[k] from
    the +y axis: the upper satellite at (y, z) = R (cos theta, sin theta), the lower one
    mirrored to -z (so the masses are equal by Eq. 9).

    Returns
    -------
    y, z_upper : ndarray, shape (sum(counts),)
        Sorted by y, m.
    """
    if len(radii) != len(counts):
        raise InputError(f"radii has {len(radii)} entries, counts {len(counts)}: give one "
                         f"count per circle", field="counts")
    ys, zs = [], []
    for k, (r, c) in enumerate(zip(radii, counts)):
        if not r > 0:
            raise InputError(f"radii[{k}] = {r}: must be > 0", field=f"radii[{k}]")
        if c < 1:
            raise InputError(f"counts[{k}] = {c}: must be >= 1", field=f"counts[{k}]")
        if sum(counts) > MAX_PAIRS:
            raise InputError(f"counts add up to {sum(counts)} pairs: more than MAX_PAIRS = "
                             f"{MAX_PAIRS}", field="counts")
        th = np.pi * (np.arange(c) + 0.5) / c
        ys.append(r * np.cos(th))
        zs.append(r * np.sin(th))
    y, z = np.concatenate(ys), np.concatenate(zs)
    order = np.argsort(y)
    return y[order], z[order]


def random_pairs(count, seed, y_range, z_upper_range, z_lower_range):
    """Pairs at evenly spaced along-track locations with random heights (Fig. 2b).

    Upper z ~ U(z_upper_range), lower z ~ U(z_lower_range), from
    ``numpy.random.default_rng(seed)``.

    Returns
    -------
    y, z_upper, z_lower : ndarray, shape (count,), m
    """
    for name, r in (("y_range", y_range), ("z_upper_range", z_upper_range),
                    ("z_lower_range", z_lower_range)):
        if len(r) != 2 or not r[0] < r[1]:
            raise InputError(f"{name} = {r}: must be [low, high] with low < high", field=name)
    if count < 1:
        raise InputError(f"count = {count}: must be >= 1", field="count")
    if count > MAX_PAIRS:
        raise InputError(f"count = {count}: more than MAX_PAIRS = {MAX_PAIRS}", field="count")
    if seed < 0:
        raise InputError(f"seed = {seed}: must be >= 0 (numpy.random.default_rng)", field="seed")
    rng = np.random.default_rng(seed)
    y = np.linspace(y_range[0], y_range[1], count)
    zu = rng.uniform(*z_upper_range, size=count)
    zl = rng.uniform(*z_lower_range, size=count)
    return y, zu, zl


def load_problem(path):
    """Read and validate a problem file.

    Parameters
    ----------
    path : str or pathlib.Path
        A ``.toml`` file in the layout of this module's docstring.

    Returns
    -------
    Problem

    Raises
    ------
    ProblemFileError
        Unreadable file, TOML syntax error, unknown key, missing field, wrong type or
        an invalid value (the message names the file and the dotted field), or a
        formation with no equilibrium (message from the equilibrium solver).
    """
    path = Path(path)
    raw = _read_toml(path)
    top = _check_keys(path, "", raw, TOP_FIELDS)
    o = _check_keys(path, "orbit", top["orbit"], ORBIT_FIELDS)
    if ("radius" in o) == ("altitude" in o):
        raise _err(path, "orbit.radius", "give exactly one of radius or altitude (m)")
    try:
        orbit = Orbit(radius=o["radius"]) if "radius" in o else Orbit.from_altitude(o["altitude"])
    except InputError as e:
        raise _err(path, f"orbit.{e.field}", str(e)) from e
    eq = _formation(path, orbit, top["formation"])

    pert = None
    if "perturbation" in top:
        p = _check_keys(path, "perturbation", top["perturbation"], PERTURBATION_FIELDS)
        rows = p["offsets"]
        if len(rows) != eq.nsats or any(len(r) != 6 for r in rows):
            raise _err(path, "perturbation.offsets",
                       f"expected {eq.nsats} rows of 6 values (dx, dy, dz in m, dvx, dvy, dvz "
                       f"in m/s), one per satellite")
        pert = np.array(rows, dtype=float)
        pert.setflags(write=False)

    kp, kd, along = (), DEFAULTS["control.kd"], DEFAULTS["control.along_track"]
    if "control" in top:
        c = _check_keys(path, "control", top["control"], CONTROL_FIELDS)
        if "kp" in c and "kp_n2" in c:
            raise _err(path, "control.kp", "give kp (1/s^2) or kp_n2 (units of n^2), not both")
        if "kp_n2" in c:
            kp = tuple(v * orbit.n**2 for v in c["kp_n2"])
        elif "kp" in c:
            kp = tuple(c["kp"])
        kd = c.get("kd", DEFAULTS["control.kd"])
        if kd < 0:
            raise _err(path, "control.kd", f"{kd}: must be >= 0 (1/s)")
        # the certificates' bound on nondimensional gains (kp / n^2, kd / n): beyond it
        # the closed-loop matrices overflow (kp = 1e308 gave infinite entries and a
        # LinAlgError in the stability report)
        if "kp_n2" in c:           # as given: v n^2 / n^2 can round past the bound
            _gain_bound(path, "control.kp_n2", c["kp_n2"], "n^2")
        else:
            _gain_bound(path, "control.kp", [v / orbit.n**2 for v in kp], "n^2")
        _gain_bound(path, "control.kd", [kd / orbit.n], "n")
        along = c.get("along_track", DEFAULTS["control.along_track"])
        if along not in ALONG_TRACK_VARIANTS:
            raise _err(path, "control.along_track",
                       f"{along!r} is not one of {', '.join(ALONG_TRACK_VARIANTS)}")

    reconf = None
    if "reconfiguration" in top:
        r = _check_keys(path, "reconfiguration", top["reconfiguration"], RECONFIG_FIELDS)
        if eq.nsats != 2:
            raise _err(path, "reconfiguration", f"the Eq. (39) law is for a two-craft pair; "
                       f"this formation has {eq.nsats} satellites")
        if not r["z1_final"] > 0:
            raise _err(path, "reconfiguration.z1_final", f"{r['z1_final']}: must be > 0 (m)")
        if not r["damping"] > 0:
            raise _err(path, "reconfiguration.damping", f"{r['damping']}: must be > 0")
        r.setdefault("start_orbits", DEFAULTS["reconfiguration.start_orbits"])
        if r["start_orbits"] < 0:
            raise _err(path, "reconfiguration.start_orbits", f"{r['start_orbits']}: must be >= 0")
        reconf = r

    ctrl = load_controller(path, top["controller"], eq) if "controller" in top else None

    return Problem(name=path.stem, path=path, source=top["source"], title=top.get("title", path.stem),
                   orbit=orbit, equilibrium=eq, perturbation=pert, kp=kp, kd=kd,
                   along_track=along, reconfiguration=reconf, controller=ctrl)


#: Folder of the paper's problem files inside the installed package (a symlink to the
#: repository's ``problems/`` in a checkout, real files in a wheel).
PROBLEM_FILES = "problem_files"


def default_problems_dir():
    """The paper's problem files shipped with the package, as a folder.

    Found with :func:`importlib.resources.files`, so it is the same in an editable
    install (the checkout's ``problems/``, through the ``momex_opt/problem_files``
    link) and in an installed wheel (a copy). ``momex reproduce --problems DIR``
    overrides it.

    Returns
    -------
    pathlib.Path
        Holding ``*.toml`` and ``reconfiguration/*.toml``.

    Raises
    ------
    InputError
        The package was installed without its data (e.g. zipped), so there is no folder.
    """
    import importlib.resources

    where = importlib.resources.files("momex_opt") / PROBLEM_FILES
    if not isinstance(where, Path) or not where.is_dir():
        raise InputError(f"problems_dir: the installed momex_opt has no {PROBLEM_FILES} "
                         f"folder ({where}); pass --problems DIR", field="problems_dir")
    return where


#: Keys of a problem or reconfiguration file that hold a random seed, by table.
SEED_TABLES = ("formation", "start", "target")


def problem_seeds(path):
    """The random seeds a problem or reconfiguration file uses, for run manifests.

    Parameters
    ----------
    path : str or pathlib.Path

    Returns
    -------
    dict or None
        ``{"formation.seed": 2}`` (``start.seed``, ``target.seed`` in reconfiguration
        files) for ``kind = "pairs_random"`` tables, None when the file uses none.
    """
    path = Path(path)
    raw = _read_toml(path)
    out = {f"{t}.seed": raw[t]["seed"] for t in SEED_TABLES
           if isinstance(raw.get(t), dict) and "seed" in raw[t]}
    return out or None


def load_controller(path, table, equilibrium):
    """Validate a ``[controller]`` table (module docstring, :data:`CONTROLLER_FIELDS`).

    Parameters
    ----------
    path : str or pathlib.Path
        The problem file, for messages.
    table : dict
        The table as read from TOML.
    equilibrium : Equilibrium
        The file's formation (n for ``kp_n2``/``kd_n``; N for per-satellite gains).

    Returns
    -------
    dict
        ``kind`` plus, for ``pd``, the keys given of ``kp`` (1/s^2, a float or a list of
        N), ``kd`` (1/s), ``max_thrust`` (m/s^2); for ``mpc`` every key of
        :data:`MPC_DEFAULTS`, filled in from there when not given.

    Raises
    ------
    ProblemFileError
        An unknown kind or key, a value of the wrong type or out of range (the message
        names the dotted field, e.g. ``controller.horizon``).
    """
    if not isinstance(table, dict):
        raise _err(path, "controller", f"must be a table, got {type(table).__name__}")
    kinds = CONTROLLER_FIELDS
    kind = table.get("kind", None)
    if kind is None:
        raise _err(path, "controller.kind", f"missing required field; one of {', '.join(kinds)}")
    if kind not in kinds:
        raise _err(path, "controller.kind", f"{kind!r} is not one of {', '.join(kinds)}")
    spec = kinds[kind]
    body = {k: v for k, v in table.items() if k != "kind"}
    for key in body:
        if key not in spec:
            raise _err(path, f"controller.{key}", f"unknown key for kind = {kind!r}; allowed "
                       f"here: {', '.join(['kind'] + sorted(spec))}")
    flags = {k for k, (_, t) in spec.items() if t == "bool"}
    for k in flags & set(body):
        if not isinstance(body[k], bool):
            raise _err(path, f"controller.{k}", f"expected true or false, got {body[k]!r}")
    c = _check_keys(path, "controller", {k: v for k, v in body.items() if k not in flags},
                    {k: v for k, v in spec.items() if k not in flags})
    c.update({k: body[k] for k in flags & set(body)})
    n = equilibrium.orbit.n
    out = {"kind": kind}
    if kind == "pd":
        if "kp" in c and "kp_n2" in c:
            raise _err(path, "controller.kp", "give kp (1/s^2) or kp_n2 (units of n^2), not both")
        if "kd" in c and "kd_n" in c:
            raise _err(path, "controller.kd", "give kd (1/s) or kd_n (units of n), not both")
        for key, scale in (("kp", 1.0), ("kp_n2", n**2)):
            if key in c:
                v = c[key]
                vals = v if isinstance(v, list) else [v]
                if len(vals) not in (1, equilibrium.nsats):
                    raise _err(path, f"controller.{key}", f"{len(vals)} values: give one "
                               f"(uniform) or one per satellite ({equilibrium.nsats})")
                if any(x < 0 for x in vals):
                    raise _err(path, f"controller.{key}", f"{v}: must be >= 0")
                _gain_bound(path, f"controller.{key}", [x * scale / n**2 for x in vals]
                            if key == "kp" else vals, "n^2")
                kp = [x * scale for x in vals]
                out["kp"] = kp[0] if len(kp) == 1 else kp
        for key, scale in (("kd", 1.0), ("kd_n", n)):
            if key in c:
                if c[key] < 0:
                    raise _err(path, f"controller.{key}", f"{c[key]}: must be >= 0")
                _gain_bound(path, f"controller.{key}",
                            [c[key] / n if key == "kd" else c[key]], "n")
                out["kd"] = c[key] * scale
        if "max_thrust" in c:
            if not c["max_thrust"] > 0:
                raise _err(path, "controller.max_thrust", f"{c['max_thrust']}: must be > 0 "
                           f"(m/s^2)")
            out["max_thrust"] = c["max_thrust"]
    elif kind == "mpc":
        for key in ("dt", "thrust_max", "deadband"):
            if key in c and not c[key] > 0:
                unit = {"dt": "s", "thrust_max": "m/s^2", "deadband": "m"}[key]
                raise _err(path, f"controller.{key}", f"{c[key]}: must be > 0 ({unit})")
        if "dt" in c and n * c["dt"] > math.pi:      # MPCController's sampling rule
            period = equilibrium.orbit.period
            raise _err(path, "controller.dt", f"{c['dt']:.9g} s is longer than half the "
                       f"orbital period, {period / 2:.9g} s: the sampled model aliases the "
                       f"orbital modes")
        if "horizon" in c and not 1 <= c["horizon"] <= MAX_HORIZON:
            raise _err(path, "controller.horizon",
                       f"{c['horizon']}: must be in 1..{MAX_HORIZON} (steps)")
        for key, allowed in _MPC_CHOICES.items():
            if key in c and c[key] not in allowed:
                raise _err(path, f"controller.{key}",
                           f"{c[key]!r} is not one of {', '.join(allowed)}")
        out.update({**MPC_DEFAULTS, **c})
    return out


# ------------------------------------------------------------------ reconfiguration files
#: Top level of a reconfiguration file (see docs/reconfiguration_files.md).
RECONFIGURATION_TOP_FIELDS = {"source": (True, "str"), "title": (False, "str"),
                              "orbit": (True, "table"), "start": (True, "table"),
                              "target": (True, "table"), "maneuver": (True, "table"),
                              "initial_deviation": (False, "table")}
#: ``[maneuver]``: exactly one of duration_orbits / duration_s; the rest optional.
MANEUVER_FIELDS = {"duration_orbits": (False, "float"), "duration_s": (False, "float"),
                   "intervals": (False, "int"), "alpha_max": (False, "floats_or_float"),
                   "alpha_rate_max": (False, "floats_or_float"),
                   "thrust_max": (False, "float"), "thrust_norm": (False, "str"),
                   "objective": (False, "str"), "isp": (False, "float"),
                   "min_distance": (False, "float"), "beam_clearance": (False, "float"),
                   "dynamics": (False, "str")}
#: ``[initial_deviation]``: one row [dx, dy, dz, dvx, dvy, dvz] (m, m/s) per satellite.
INITIAL_DEVIATION_FIELDS = {"offsets": (True, "floats2")}


@dataclass(frozen=True, eq=False)
class ReconfigurationFile:
    """A loaded, validated reconfiguration file.

    Attributes
    ----------
    name : str
        File stem.
    path : pathlib.Path
    source : str
        Where in the paper the case comes from.
    title : str
    orbit : Orbit
    problem : momex_opt.ocp.ReconfigurationProblem
        The manoeuvre, validated (SI units: the duration in s).
    duration_orbits : float
        ``problem.duration`` in orbital periods 2 pi / n.
    """

    name: str
    path: Path
    source: str
    title: str
    orbit: Orbit
    problem: object
    duration_orbits: float


#: Largest problem or reconfiguration file read, bytes (the paper's are about 1 kB).
MAX_PROBLEM_FILE_BYTES = 16 * 1024 * 1024


def _read_bytes(path):
    """The bytes of a regular file of at most :data:`MAX_PROBLEM_FILE_BYTES`: a pipe is
    not waited on (opened non-blocking), a device not read without end."""
    import os
    import stat

    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    with os.fdopen(fd, "rb") as f:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise IsADirectoryError(path)
        if not stat.S_ISREG(st.st_mode):
            raise ProblemFileError(f"{path}: not a regular file (a device or pipe); problem "
                                   f"files are UTF-8 TOML files", field="path")
        data = f.read(MAX_PROBLEM_FILE_BYTES + 1)
    if len(data) > MAX_PROBLEM_FILE_BYTES:
        raise ProblemFileError(f"{path}: larger than MAX_PROBLEM_FILE_BYTES = "
                               f"{MAX_PROBLEM_FILE_BYTES} bytes; not a problem file",
                               field="path")
    return data


def _read_toml(path):
    """The parsed TOML of ``path``; unreadable or malformed files as ProblemFileError."""
    try:
        text = _read_bytes(path).decode("utf-8")
        # as read_text did: universal newlines
        return tomllib.loads(text.replace("\r\n", "\n").replace("\r", "\n"))
    except FileNotFoundError:
        raise ProblemFileError(f"{path}: no such problem file", field="path") from None
    except IsADirectoryError:
        raise ProblemFileError(f"{path}: a folder, not a problem file (.toml)",
                               field="path") from None
    except UnicodeDecodeError as e:
        raise ProblemFileError(f"{path}: not UTF-8 text (byte {e.start}): problem files are "
                               f"UTF-8 TOML", field="path") from None
    except OSError as e:
        raise ProblemFileError(f"{path}: cannot be read ({e.strerror})", field="path") from None
    except tomllib.TOMLDecodeError as e:
        raise ProblemFileError(f"{path}: not valid TOML: {e}", field="path") from None
    except ProblemFileError:
        raise
    except ValueError as e:     # an integer literal of more than 4300 digits
        raise ProblemFileError(f"{path}: not valid TOML: {str(e).split(';')[0]}",
                               field="path") from None


def _orbit_of(path, table):
    o = _check_keys(path, "orbit", table, ORBIT_FIELDS)
    if ("radius" in o) == ("altitude" in o):
        raise _err(path, "orbit.radius", "give exactly one of radius or altitude (m)")
    try:
        return Orbit(radius=o["radius"]) if "radius" in o else Orbit.from_altitude(o["altitude"])
    except InputError as e:
        raise _err(path, f"orbit.{e.field}", str(e)) from e


def _formation_at(path, orbit, spec, where):
    """:func:`_formation` for a table named ``where`` (``start``, ``target``): the same
    kinds and checks, the error's dotted field and message moved from ``formation``."""
    try:
        return _formation(path, orbit, spec)
    except ProblemFileError as e:
        head = (e.field or "").split(".")[0]
        if head != "formation":
            raise
        field = where + e.field[len("formation"):]
        msg = str(e)[len(f"{path}: {e.field}: "):]
        raise _err(path, field, msg) from e


def _maneuver_field(name, given):
    """Dotted file field of a ReconfigurationProblem InputError field."""
    if name is None:
        return "maneuver"
    if name.startswith(("target.", "start.")):
        return name
    if name == "duration":
        return "maneuver." + ("duration_s" if "duration_s" in given else "duration_orbits")
    if name == "initial_deviation":
        return "initial_deviation.offsets"
    return f"maneuver.{name}"


def load_reconfiguration(path, check_intervals=True):
    """Read and validate a reconfiguration file (minimum-propellant manoeuvre).

    The layout is documented key by key in ``docs/reconfiguration_files.md``: ``source``,
    ``title``, ``[orbit]`` as in :func:`load_problem`, ``[start]`` and ``[target]``
    formation tables in the format of ``[formation]`` (same kinds), ``[maneuver]`` (one of
    ``duration_orbits`` / ``duration_s``, and the options of
    :class:`~momex_opt.ocp.ReconfigurationProblem`), optional ``[initial_deviation]``.

    Parameters
    ----------
    path : str or pathlib.Path
    check_intervals : bool
        Refuse a ``maneuver.intervals`` too few for the automatic RK4 substeps (default).
        False for a caller that replaces the intervals and checks its own value
        (``momex reconfigure --intervals``: a 40-interval file solved at 160 was
        refused for its 40).

    Returns
    -------
    ReconfigurationFile

    Raises
    ------
    ProblemFileError
        Before any solver runs: unreadable file, TOML syntax, unknown key, missing
        field, wrong type, an invalid value, a formation with no equilibrium, or a rule of
        :class:`~momex_opt.ocp.ReconfigurationProblem` (other masses or links at the
        target, alpha_max below the target's forces, min_distance larger than the start
        or target spacing, ...). The message names the file and the dotted field
        (``maneuver.min_distance``, ``target.masses``, ...).
    """
    from .ocp.models import Scaling
    from .ocp.problem import ReconfigurationProblem
    from .ocp.scp import check_substeps

    check_intervals = boolean("check_intervals", check_intervals)
    path = Path(path)
    top = _check_keys(path, "", _read_toml(path), RECONFIGURATION_TOP_FIELDS)
    orbit = _orbit_of(path, top["orbit"])
    start = _formation_at(path, orbit, top["start"], "start")
    target = _formation_at(path, orbit, top["target"], "target")
    m = _check_keys(path, "maneuver", top["maneuver"], MANEUVER_FIELDS)
    if ("duration_orbits" in m) == ("duration_s" in m):
        raise _err(path, "maneuver.duration_orbits",
                   "give exactly one of duration_orbits (orbital periods) or duration_s (s)")
    key = "duration_orbits" if "duration_orbits" in m else "duration_s"
    if not m[key] > 0:
        raise _err(path, f"maneuver.{key}", f"{m[key]}: must be > 0")
    period = 2.0 * math.pi / orbit.n
    duration = m[key] * period if key == "duration_orbits" else m[key]
    dev = None
    if "initial_deviation" in top:
        d = _check_keys(path, "initial_deviation", top["initial_deviation"],
                        INITIAL_DEVIATION_FIELDS)
        rows = d["offsets"]
        if len(rows) != start.nsats or any(len(r) != 6 for r in rows):
            raise _err(path, "initial_deviation.offsets",
                       f"expected {start.nsats} rows of 6 values (dx, dy, dz in m, dvx, dvy, "
                       f"dvz in m/s), one per satellite")
        dev = np.array(rows, dtype=float)
    options = {k: v for k, v in m.items() if k not in ("duration_orbits", "duration_s")}
    try:
        problem = ReconfigurationProblem(start, target, duration, initial_deviation=dev,
                                         **options)
        # the file is solved with the automatic RK4 substeps: too few intervals for them
        # is a rule of the file too (momex reconfigure would only find it when solving)
        if check_intervals:
            check_substeps(problem, Scaling.of(problem))
    except InputError as e:
        raise _err(path, _maneuver_field(e.field, m), str(e)) from e
    return ReconfigurationFile(name=path.stem, path=path, source=top["source"],
                               title=top.get("title", path.stem), orbit=orbit,
                               problem=problem, duration_orbits=duration / period)
