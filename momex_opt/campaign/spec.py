"""The campaign specification: what to fly, how often, and what to disperse.

A campaign is a problem file (the nominal formation), a controller, a number of Monte
Carlo runs with a root seed, the dispersions drawn for each run and an optional grid
(``[sweep]``) over numeric controller settings, crossed with the dispersions. The same
spec is a TOML file (:meth:`Campaign.from_toml`) or Python objects
(:class:`Campaign`, :class:`Dispersions`); both go through the same checks, so bad
input raises :class:`~momex_opt.exceptions.InputError` (a
:class:`~momex_opt.exceptions.ProblemFileError` for a file, naming it) with the field,
the value and the rule before any run starts.

File layout
-----------
::

    [campaign]
    problem = "../eq45_two_craft.toml"   # problem file, relative to this file
    runs = 200                           # Monte Carlo runs per sweep point (>= 1)
    seed = 2024                          # root seed (integer, 0 .. 2**128 - 1)
    orbits = 30.0                        # length of each run, orbital periods
    j2 = true
    control_period = 60.0                # s, sample-and-hold (optional; MPC: its dt)
    tolerance = 1.0                      # m, on max in-plane deviation (optional)
    isp = 220.0                          # s, for the propellant (optional)
    block_size = 25                      # runs per Parquet file (optional, <= MAX_RUNS)

    [controller]
    kind = "pd"                          # pd | state_feedback | mpc | trajectory
    kp_n2 = 5.0                          # the settings of that kind (CONTROLLER_KEYS)

    [dispersions]                        # every key optional, default none
    initial_sigma = [0.01, 0.01, 0.01, 1e-5, 1e-5, 1e-5]   # m, m, m, m/s, m/s, m/s
    mass_rel_sigma = 0.02                # relative, normal
    separation_rel_sigma = 0.01          # relative, normal, per link
    inclination_deg = [40.0, 60.0]       # uniform, degrees
    alpha_noise_rel = 0.01               # relative, normal, per noise period and link
    alpha_bias_rel = 0.005               # relative, normal, per run and link
    thrust_noise_rel = 0.05              # relative, normal, per noise period and axis
    noise_period = 10.0                  # s; default the control period

    [sweep]                              # optional grid over numeric controller settings
    kp_n2 = [4.01, 5.0, 8.0]

Problem files
-------------
For ``pd``, ``state_feedback`` and ``mpc`` the problem is an ordinary problem file
(:func:`momex_opt.problems.load_problem`); for ``trajectory`` it is a reconfiguration
file (:func:`momex_opt.problems.load_reconfiguration`) whose nominal optimum is solved
once and tracked in every run.

Why this package is in layer 8
------------------------------
A campaign is defined by a file that names a problem file, so reading it needs the
problem loaders of :mod:`momex_opt.problems` (layer 8); nothing below that layer needs
campaigns. The campaign modules therefore sit beside ``problems`` and below nothing but
``cli`` (which imports them, in the same layer and without a cycle).
"""

import itertools
import math
import sys
from dataclasses import dataclass
from pathlib import Path
import tomllib

import numpy as np

from .._validate import _short, integer_value, real_scalar, shown
from ..exceptions import InputError, ProblemFileError
from ..problems import (CONTROLLER_FIELDS, Problem, ReconfigurationFile, load_controller,
                        load_problem, load_reconfiguration)
from ..linear import ALONG_TRACK_VARIANTS

#: Version of the spec layout hashed into :attr:`Campaign.spec_hash`.
SPEC_FORMAT = "momex_opt.campaign/2"   # 2: sweep as ordered [key, values] pairs
#: Controller kinds of a campaign.
KINDS = ("pd", "state_feedback", "mpc", "trajectory")
#: Keys of ``[controller]`` per kind, besides ``kind`` (pd and mpc: those of
#: :data:`momex_opt.problems.CONTROLLER_FIELDS`; pd adds ``along_track``).
CONTROLLER_KEYS = {
    "pd": tuple(CONTROLLER_FIELDS["pd"]) + ("along_track",),
    "state_feedback": ("K", "max_thrust"),
    "mpc": tuple(CONTROLLER_FIELDS["mpc"]),
    "trajectory": ("kp_n2", "kd_n", "along_track"),
}
#: Numeric controller settings a ``[sweep]`` may vary, per kind.
SWEEPABLE = {
    "pd": ("kp_n2", "kp", "kd_n", "kd", "max_thrust"),
    "state_feedback": ("max_thrust",),
    "mpc": ("dt", "horizon", "thrust_max", "deadband"),
    "trajectory": ("kp_n2", "kd_n"),
}
#: Keys of ``[campaign]``: (required, kind).
CAMPAIGN_KEYS = {"problem": (True, "str"), "runs": (True, "int"), "seed": (True, "int"),
                 "orbits": (True, "float"), "j2": (True, "bool"),
                 "control_period": (False, "float"), "tolerance": (False, "float"),
                 "isp": (False, "float"), "block_size": (False, "int"),
                 "title": (False, "str")}
#: Keys of ``[dispersions]``.
DISPERSION_KEYS = ("initial_sigma", "mass_rel_sigma", "separation_rel_sigma",
                   "inclination_deg", "alpha_noise_rel", "alpha_bias_rel",
                   "thrust_noise_rel", "noise_period")
#: Largest number of runs (sweep points x runs) a campaign may hold.
MAX_RUNS = 10_000_000
#: Largest root seed: ``numpy.random.SeedSequence`` pools its entropy into 128 bits
#: (4 words of 32 bits), so a larger seed gives no stream a 128-bit one could not; and
#: the seed is stored in the spec (JSON) and printed, which a 4300-digit one cannot be.
MAX_SEED = 2**128 - 1
#: Longest run, orbits.
MAX_ORBITS = 1000.0
#: Default runs per Parquet block file.
DEFAULT_BLOCK_SIZE = 25
#: Largest relative sigma: beyond 0.5 a normal draw makes a mass or a force negative
#: one time in 44, which is a typo more often than a study.
MAX_REL_SIGMA = 0.5


def _r(value):
    """``repr(value)`` for a message, as before; a stand-in for what Python cannot print
    (an integer of more than 4300 digits, alone or inside a list)."""
    try:
        return repr(shown(value))
    except ValueError:
        return _short(value)


def _number(field, value, *, positive=False, nonnegative=False, integer=False):
    """A finite real (or integer) from a TOML/Python value; InputError naming ``field``."""
    if isinstance(value, (bool, np.bool_)):
        raise InputError(f"{field} = {value!r}: must be a number, not a boolean", field=field)
    if not integer:    # the package's one real-number check (finite, sign rules)
        if not isinstance(value, (int, float, np.integer, np.floating)):
            raise InputError(f"{field} = {_r(value)}: must be a number", field=field)
        return real_scalar(field, value, positive=positive, nonnegative=nonnegative)
    if integer_value(value) is None:
        raise InputError(f"{field} = {_r(value)}: must be an integer", field=field)
    value = integer_value(value)
    if positive and not value > 0:
        raise InputError(f"{field} = {shown(value)}: must be > 0", field=field)
    if nonnegative and not value >= 0:
        raise InputError(f"{field} = {shown(value)}: must be >= 0", field=field)
    return value


def _sequence(value):
    """An ordered 1-D sequence (list, tuple, 1-D array): not a set, dict or string, whose
    order (which axis, which bound) would be arbitrary or meaningless."""
    if isinstance(value, np.ndarray):
        return value.ndim == 1
    return isinstance(value, (list, tuple))


@dataclass(frozen=True)
class Dispersions:
    """What is drawn for every run (all default to none).

    Parameters
    ----------
    initial_sigma : sequence of 6 float
        Standard deviations of the initial Hill-frame error of every satellite, per
        axis ``[x, y, z, x', y', z']``, m and m/s (>= 0); normal, independent.
    mass_rel_sigma : float
        Relative standard deviation of each mass (normal): ``m_i (1 + s e_i)``.
    separation_rel_sigma : float
        Relative standard deviation of each link's length (normal, per link).
    inclination_deg : (float, float)
        Inclination of the reference orbit, uniform on ``[low, high]``, degrees
        (``low <= high`` within [-180, 180]; equal ends fix it). Default ``(45, 45)``,
        the simulator's default inclination.
    alpha_noise_rel : float
        Relative standard deviation of each exchange force, drawn anew every noise
        period and link (normal).
    alpha_bias_rel : float
        Relative standard deviation of a constant force bias per run and link (normal).
    thrust_noise_rel : float
        Relative standard deviation of each thrust component, every noise period
        (normal).
    noise_period : float, optional
        Length of a noise period, s (> 0). Default: the run's control period; a
        continuous controller with actuator noise needs one.

    Raises
    ------
    InputError
        A negative, non-finite or too large sigma (> :data:`MAX_REL_SIGMA` for the
        relative ones), a wrong length, an inclination range not ``low <= high`` in
        [-180, 180] degrees.
    """

    initial_sigma: tuple = (0.0,) * 6
    mass_rel_sigma: float = 0.0
    separation_rel_sigma: float = 0.0
    inclination_deg: tuple = (45.0, 45.0)
    alpha_noise_rel: float = 0.0
    alpha_bias_rel: float = 0.0
    thrust_noise_rel: float = 0.0
    noise_period: object = None

    def __post_init__(self):
        self.validate("")

    def validate(self, where):
        """Check every field; errors name ``where + field`` (``"dispersions."`` in files)."""
        sig = self.initial_sigma
        if not _sequence(sig) or len(sig) != 6:
            raise InputError(f"{where}initial_sigma = {_r(sig)}: must be 6 standard deviations "
                             f"[x, y, z (m), x', y', z' (m/s)]", field=f"{where}initial_sigma")
        sig = tuple(_number(f"{where}initial_sigma[{k}]", v, nonnegative=True)
                    for k, v in enumerate(sig))
        object.__setattr__(self, "initial_sigma", sig)
        for name in ("mass_rel_sigma", "separation_rel_sigma", "alpha_noise_rel",
                     "alpha_bias_rel", "thrust_noise_rel"):
            v = _number(f"{where}{name}", getattr(self, name), nonnegative=True)
            if v > MAX_REL_SIGMA:
                raise InputError(f"{where}{name} = {v}: must be <= {MAX_REL_SIGMA} (a "
                                 f"relative standard deviation)", field=f"{where}{name}")
            object.__setattr__(self, name, v)
        inc = self.inclination_deg
        if not _sequence(inc) or len(inc) != 2:
            raise InputError(f"{where}inclination_deg = {_r(inc)}: must be [low, high] in "
                             f"degrees", field=f"{where}inclination_deg")
        lo, hi = (_number(f"{where}inclination_deg[{k}]", v) for k, v in enumerate(inc))
        if not -180.0 <= lo <= hi <= 180.0:
            raise InputError(f"{where}inclination_deg = [{lo}, {hi}]: must have -180 <= low "
                             f"<= high <= 180 (degrees)", field=f"{where}inclination_deg")
        object.__setattr__(self, "inclination_deg", (lo, hi))
        if self.noise_period is not None:
            object.__setattr__(self, "noise_period", _number(
                f"{where}noise_period", self.noise_period, positive=True))

    @property
    def actuator_noise(self):
        """True if any actuator noise or bias is drawn."""
        return bool(self.alpha_noise_rel or self.alpha_bias_rel or self.thrust_noise_rel)

    def to_dict(self):
        """JSON-ready fields (the file's keys and units)."""
        return {"initial_sigma": list(self.initial_sigma),
                "mass_rel_sigma": self.mass_rel_sigma,
                "separation_rel_sigma": self.separation_rel_sigma,
                "inclination_deg": list(self.inclination_deg),
                "alpha_noise_rel": self.alpha_noise_rel, "alpha_bias_rel": self.alpha_bias_rel,
                "thrust_noise_rel": self.thrust_noise_rel, "noise_period": self.noise_period}


def _check_keys(where, table, allowed):
    if not isinstance(table, dict):
        raise InputError(f"{where or 'campaign file'}: must be a table, got "
                         f"{type(table).__name__}", field=where)
    for key in table:
        if key not in allowed:
            raise InputError(f"{where}.{key}: unknown key; allowed here: "
                             f"{', '.join(sorted(allowed))}", field=f"{where}.{key}")


class Campaign:
    """A Monte Carlo campaign (module docstring): spec, draws, runs, results.

    Parameters
    ----------
    problem : str, pathlib.Path, Problem or ReconfigurationFile
        The nominal case: a problem file (a reconfiguration file for
        ``kind = "trajectory"``), a path to one, or one already loaded.
    runs : int
        Monte Carlo runs per sweep point (>= 1).
    seed : int
        Root seed (0 <= seed <= :data:`MAX_SEED` = 2**128 - 1); run ``i`` draws from
        ``SeedSequence(seed).spawn(runs)[i % runs]`` (:mod:`momex_opt.campaign.draws`).
    orbits : float
        Length of each run, orbital periods of the nominal orbit (> 0, <= 1000).
    j2 : bool
        Include Earth's J2.
    controller : dict
        ``{"kind": ..., settings}`` in the file's keys and units (:data:`CONTROLLER_KEYS`;
        gains as ``kp_n2``/``kd_n`` in units of n^2 and n, or ``kp``/``kd`` in SI).
    dispersions : Dispersions or dict, optional
    sweep : dict, optional
        ``{setting: [values]}`` over :data:`SWEEPABLE` settings of the kind; the grid is
        the Cartesian product in the given key order, each point flown ``runs`` times
        with the same draws (common random numbers).
    control_period : float, optional
        Sample-and-hold period, s. MPC: its ``dt`` (a different value is refused);
        trajectory: default the plan's interval.
    tolerance : float, optional
        Bound on the max in-plane deviation, m (> 0): ``within_tolerance`` of each row.
    isp : float, optional
        Specific impulse for the propellant, s (> 0).
    block_size : int
        Runs per Parquet file (1 <= block_size <= :data:`MAX_RUNS`).
    name : str, optional
        Default: the campaign file's stem, else the problem's name.
    title : str, optional
    path : pathlib.Path, optional
        The campaign file, if it came from one.

    Raises
    ------
    InputError
        Any rule of the module docstring, before anything runs.
    """

    def __init__(self, problem, runs, seed, orbits, j2=True, controller=None,
                 dispersions=None, sweep=None, control_period=None, tolerance=None, isp=None,
                 block_size=DEFAULT_BLOCK_SIZE, name=None, title=None, path=None, _where=None):
        w = _where or {}
        cw, kw, dw, sw = (w.get(k, "") for k in ("campaign", "controller", "dispersions",
                                                  "sweep"))
        self.path = None if path is None else Path(path)
        for key, value, where in (("name", name, ""), ("title", title, cw)):
            if value is not None and not (isinstance(value, str) and value.strip()):
                raise InputError(f"{where}{key} = {_r(value)}: must be a non-empty string",
                                 field=f"{where}{key}")
        self.runs = _number(f"{cw}runs", runs, integer=True)
        if self.runs < 1:
            raise InputError(f"{cw}runs = {shown(self.runs)}: must be >= 1", field=f"{cw}runs")
        if self.runs > MAX_RUNS:     # before any sweep: the runs alone are too many
            raise InputError(f"{cw}runs = {_short(self.runs)}: must be <= MAX_RUNS = "
                             f"{MAX_RUNS}", field=f"{cw}runs")
        self.seed = _number(f"{cw}seed", seed, integer=True, nonnegative=True)
        if self.seed > MAX_SEED:
            raise InputError(f"{cw}seed = {shown(self.seed)}: must be <= MAX_SEED = 2**128 - 1 "
                             f"(SeedSequence pools 128 bits of entropy)", field=f"{cw}seed")
        self.orbits = _number(f"{cw}orbits", orbits, positive=True)
        if self.orbits > MAX_ORBITS:
            raise InputError(f"{cw}orbits = {self.orbits}: must be <= {MAX_ORBITS:g}",
                             field=f"{cw}orbits")
        if not isinstance(j2, (bool, np.bool_)):
            raise InputError(f"{cw}j2 = {_r(j2)}: must be true or false", field=f"{cw}j2")
        self.j2 = bool(j2)
        self.control_period = None if control_period is None else _number(
            f"{cw}control_period", control_period, positive=True)
        self.tolerance = None if tolerance is None else _number(
            f"{cw}tolerance", tolerance, positive=True)
        self.isp = None if isp is None else _number(f"{cw}isp", isp, positive=True)
        self.block_size = _number(f"{cw}block_size", block_size, integer=True)
        if self.block_size < 1:
            raise InputError(f"{cw}block_size = {shown(self.block_size)}: must be >= 1",
                             field=f"{cw}block_size")
        if self.block_size > MAX_RUNS:    # a block holds at most every run of a campaign
            raise InputError(f"{cw}block_size = {shown(self.block_size)}: must be <= "
                             f"MAX_RUNS = {MAX_RUNS}", field=f"{cw}block_size")
        if dispersions is None:
            dispersions = Dispersions()
        elif isinstance(dispersions, dict):
            for key in dispersions:
                if key not in DISPERSION_KEYS:
                    raise InputError(f"{dw}{key}: unknown dispersion; allowed: "
                                     f"{', '.join(DISPERSION_KEYS)}", field=f"{dw}{key}")
            d = Dispersions.__new__(Dispersions)
            defaults = Dispersions()
            for key in DISPERSION_KEYS:
                object.__setattr__(d, key, dispersions.get(key, getattr(defaults, key)))
            d.validate(dw)
            dispersions = d
        elif not isinstance(dispersions, Dispersions):
            raise InputError(f"dispersions = {_r(dispersions)}: must be a Dispersions or a "
                             f"dict", field="dispersions")
        self.dispersions = dispersions
        if not isinstance(controller, dict) or "kind" not in controller:
            raise InputError(f"{kw}kind: missing; the controller is a table with kind = one "
                             f"of {', '.join(KINDS)}", field=f"{kw}kind")
        kind = controller["kind"]
        if kind not in KINDS:
            raise InputError(f"{kw}kind = {_r(kind)}: must be one of {', '.join(KINDS)}",
                             field=f"{kw}kind")
        self.kind = kind
        for key in controller:
            if key != "kind" and key not in CONTROLLER_KEYS[kind]:
                raise InputError(f"{kw}{key}: unknown key for kind = {kind!r}; allowed: "
                                 f"{', '.join(('kind',) + CONTROLLER_KEYS[kind])}",
                                 field=f"{kw}{key}")
        self.controller = dict(controller)
        self.problem = self._load_problem(problem, cw)
        # the problem file's hash when it was loaded: an edit of the file afterwards (during
        # a long run, say) must not change this campaign's spec hash half-way
        from ..results import file_sha256
        ppath = Path(self.problem.path)
        self.problem_sha256 = file_sha256(ppath) if ppath.is_file() else None
        self.sweep = self._check_sweep(sweep or {}, kw, sw)
        self.points = tuple(dict(zip(self.sweep, values))
                            for values in itertools.product(*self.sweep.values()))
        # every grid point's controller settings, validated now (before any run)
        self.settings = tuple(self._controller_settings({**self.controller, **p}, kw)
                              for p in self.points)
        self._check_periods(cw, dw)
        self.name = name or (self.path.stem if self.path else self.problem.name)
        self.title = title or self.name
        self._plan = None

    # ----------------------------------------------------------------- loading
    @classmethod
    def from_toml(cls, path):
        """Read and validate a campaign file (module docstring).

        Parameters
        ----------
        path : str or pathlib.Path

        Returns
        -------
        Campaign

        Raises
        ------
        ProblemFileError
            Unreadable file, bad TOML, an unknown table or key, a missing field, a value
            out of range, a missing problem file: the message names the file and the
            dotted field (``dispersions.mass_rel_sigma``).
        """
        path = Path(path)
        try:
            raw = tomllib.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ProblemFileError(f"{path}: no such campaign file", field="path") from None
        except (OSError, UnicodeDecodeError) as e:     # a folder, no permission, a loop
            raise ProblemFileError(f"{path}: cannot be read as a UTF-8 TOML file ({e})",
                                   field="path") from None
        except tomllib.TOMLDecodeError as e:
            raise ProblemFileError(f"{path}: not valid TOML: {e}", field="path") from None
        except ValueError:          # tomllib's int(): a literal of more than 4300 digits
            raise ProblemFileError(f"{path}: cannot be read: an integer of more than "
                                   f"{sys.get_int_max_str_digits()} digits (no campaign "
                                   f"setting needs one)", field="path") from None
        try:
            _check_keys("", raw, ("campaign", "controller", "dispersions", "sweep"))
            for table in ("campaign", "controller"):
                if table not in raw:
                    raise InputError(f"[{table}]: missing required table", field=table)
            c = raw["campaign"]
            _check_keys("campaign", c, CAMPAIGN_KEYS)
            for key, (required, _) in CAMPAIGN_KEYS.items():
                if required and key not in c:
                    raise InputError(f"campaign.{key}: missing required field",
                                     field=f"campaign.{key}")
            if not isinstance(c["problem"], str):
                raise InputError(f"campaign.problem = {_r(c['problem'])}: must be a path "
                                 f"(string)", field="campaign.problem")
            _check_keys("controller", raw["controller"], ("kind",) + tuple(
                {k for ks in CONTROLLER_KEYS.values() for k in ks}))
            disp = raw.get("dispersions", {})
            _check_keys("dispersions", disp, DISPERSION_KEYS)
            sweep = raw.get("sweep", {})
            _check_keys("sweep", sweep, tuple({k for ks in SWEEPABLE.values() for k in ks}))
            problem = (path.parent / c["problem"])
            return cls(problem=problem, runs=c["runs"], seed=c["seed"], orbits=c["orbits"],
                       j2=c["j2"], controller=raw["controller"], dispersions=disp,
                       sweep=sweep, control_period=c.get("control_period"),
                       tolerance=c.get("tolerance"), isp=c.get("isp"),
                       block_size=c.get("block_size", DEFAULT_BLOCK_SIZE),
                       title=c.get("title"), path=path,
                       _where={"campaign": "campaign.", "controller": "controller.",
                               "dispersions": "dispersions.", "sweep": "sweep."})
        except ProblemFileError as e:
            if str(e).startswith(f"{path}:"):
                raise
            raise ProblemFileError(f"{path}: {e}", field=e.field) from None
        except InputError as e:
            raise ProblemFileError(f"{path}: {e}", field=e.field) from None

    def _load_problem(self, problem, cw):
        want = ReconfigurationFile if self.kind == "trajectory" else Problem
        if isinstance(problem, (str, Path)):
            p = Path(problem)
            if not p.is_file():
                raise InputError(f"{cw}problem = {str(problem)!r}: no such problem file"
                                 + (" (relative to the campaign file)" if cw else ""),
                                 field=f"{cw}problem")
            try:
                problem = (load_reconfiguration(p) if want is ReconfigurationFile
                           else load_problem(p))
            except ProblemFileError as e:
                need = ("; kind = 'trajectory' reads a reconfiguration file (start, target, "
                        "maneuver)" if want is ReconfigurationFile else "")
                raise InputError(f"{cw}problem: {e}{need}", field=f"{cw}problem") from None
        if not isinstance(problem, want):
            what = ("a reconfiguration file (start, target, maneuver)"
                    if want is ReconfigurationFile else "a problem file")
            raise InputError(f"{cw}problem is a {type(problem).__name__}: kind = "
                             f"{self.kind!r} needs {what}", field=f"{cw}problem")
        return problem

    def _check_sweep(self, sweep, kw, sw):
        if not isinstance(sweep, dict):
            raise InputError(f"sweep = {_r(sweep)}: must be a table {{setting: [values]}}",
                             field="sweep")
        out = {}
        for key, values in sweep.items():
            if key not in SWEEPABLE[self.kind]:
                raise InputError(f"{sw}{key}: not a sweepable setting of kind = "
                                 f"{self.kind!r}; allowed: {', '.join(SWEEPABLE[self.kind])}",
                                 field=f"{sw}{key}")
            if key in self.controller:
                raise InputError(f"{sw}{key}: also set in the controller ({kw}{key}); give "
                                 f"it in one place", field=f"{sw}{key}")
            if not isinstance(values, (list, tuple)) or not values:
                raise InputError(f"{sw}{key} = {_r(values)}: must be a non-empty list of "
                                 f"values", field=f"{sw}{key}")
            integer = key == "horizon"
            vals = tuple(_number(f"{sw}{key}[{k}]", v, integer=integer)
                         for k, v in enumerate(values))
            if len(set(vals)) != len(vals):
                raise InputError(f"{sw}{key} = {_r(list(vals))}: values must be distinct",
                                 field=f"{sw}{key}")
            out[key] = vals
        npoints = math.prod(len(v) for v in out.values())
        if npoints * self.runs > MAX_RUNS:
            raise InputError(f"{npoints} sweep points x {self.runs} runs: more than "
                             f"MAX_RUNS = {MAX_RUNS}", field=f"{sw}" or "sweep")
        return out

    def _controller_settings(self, table, kw):
        """One grid point's controller settings in SI (validated)."""
        eq = self.nominal_equilibrium
        n = eq.n
        kind = table["kind"]
        label = self.path or "campaign"
        if kind in ("pd", "mpc"):
            body = {k: v for k, v in table.items() if k != "along_track"}
            try:
                out = load_controller(label, body, eq)
            except ProblemFileError as e:
                msg = str(e)[len(f"{label}: "):] if str(e).startswith(f"{label}: ") else str(e)
                field = (e.field or "controller").replace("controller.", kw, 1)
                raise InputError(msg.replace("controller.", kw, 1), field=field) from None
            if kind == "pd":
                if "kp" not in out:
                    raise InputError(f"{kw}kp_n2: missing; a PD campaign needs kp_n2 (units "
                                     f"of n^2) or kp (1/s^2), in [controller] or [sweep]",
                                     field=f"{kw}kp_n2")
                out.setdefault("kd", 0.0)
                out["along_track"] = self._along(table, kw)
            return out
        if kind == "state_feedback":
            if "K" not in table:
                raise InputError(f"{kw}K: missing; the state-feedback gain (2N x 4N, SI, "
                                 f"u = K x of momex_opt.linear)", field=f"{kw}K")
            N = eq.nsats
            rows = table["K"]
            if isinstance(rows, np.ndarray):
                rows = rows.tolist()
            if not isinstance(rows, (list, tuple)) or not all(
                    isinstance(r, (list, tuple)) for r in rows):
                raise InputError(f"{kw}K: must be a matrix (a list of rows) of numbers",
                                 field=f"{kw}K")
            # every entry a real number: np.array(dtype=float) would take "1e-6" or True
            vals = [[_number(f"{kw}K[{i}][{j}]", v) for j, v in enumerate(r)]
                    for i, r in enumerate(rows)]
            try:
                K = np.array(vals, dtype=float)
            except (TypeError, ValueError):
                raise InputError(f"{kw}K: must be a matrix of numbers (rows of equal length)",
                                 field=f"{kw}K") from None
            if K.shape != (2 * N, 4 * N) or not np.isfinite(K).all():
                raise InputError(f"{kw}K has shape {K.shape}: expected ({2 * N}, {4 * N}), "
                                 f"finite", field=f"{kw}K")
            out = {"kind": kind, "K": K.tolist()}
            if "max_thrust" in table:
                out["max_thrust"] = _number(f"{kw}max_thrust", table["max_thrust"],
                                            positive=True)
            return out
        # trajectory
        out = {"kind": kind, "along_track": self._along(table, kw)}
        if "kp_n2" in table:
            out["kp"] = _number(f"{kw}kp_n2", table["kp_n2"], nonnegative=True) * n**2
        if "kd_n" in table:
            out["kd"] = _number(f"{kw}kd_n", table["kd_n"], nonnegative=True) * n
        return out

    def _along(self, table, kw):
        default = getattr(self.problem, "along_track", "absolute")
        along = table.get("along_track", default)
        if along not in ALONG_TRACK_VARIANTS:
            raise InputError(f"{kw}along_track = {_r(along)}: must be one of "
                             f"{', '.join(ALONG_TRACK_VARIANTS)}", field=f"{kw}along_track")
        return along

    def _check_periods(self, cw, dw):
        d = self.dispersions
        eq = self.nominal_equilibrium
        if self.kind == "mpc":
            dts = {s["dt"] for s in self.settings}
            if self.control_period is not None and dts != {self.control_period}:
                raise InputError(f"{cw}control_period = {self.control_period} s: an MPC "
                                 f"runs at its own dt ({sorted(dts)} s); leave it out",
                                 field=f"{cw}control_period")
        if (d.alpha_noise_rel or d.thrust_noise_rel) and d.noise_period is None \
                and self.control_period is None and self.kind in ("pd", "state_feedback"):
            raise InputError(f"{dw}noise_period: actuator noise is drawn per period; give "
                             f"{dw}noise_period (s) or {cw}control_period for a continuous "
                             f"controller", field=f"{dw}noise_period")
        if d.noise_period is not None:
            from ..sim.simulate import MAX_STEPS
            T = self.orbits * eq.orbit.period
            if T / d.noise_period > MAX_STEPS:      # one held segment per noise period
                raise InputError(f"{dw}noise_period = {d.noise_period!r} s: "
                                 f"{T / d.noise_period:.3g} noise periods over the "
                                 f"{T:.6g} s run, more than the simulator's MAX_STEPS = "
                                 f"{MAX_STEPS:g}", field=f"{dw}noise_period")
        if self.dispersions.separation_rel_sigma or self.dispersions.mass_rel_sigma:
            from .draws import chain_layout
            chain_layout(self.nominal_equilibrium, field=f"{dw}separation_rel_sigma")

    # ------------------------------------------------------------- properties
    @property
    def nominal_equilibrium(self):
        """The undispersed formation (the start formation for ``trajectory``)."""
        p = self.problem
        return p.problem.start if isinstance(p, ReconfigurationFile) else p.equilibrium

    @property
    def npoints(self):
        """Number of sweep points (1 without a sweep)."""
        return len(self.points)

    @property
    def total_runs(self):
        """``npoints * runs``: the rows of the result."""
        return self.npoints * self.runs

    def split(self, index):
        """``(point, sample)`` of run ``index``: ``index = point * runs + sample``."""
        index = _number("index", index, integer=True)
        if not 0 <= index < self.total_runs:
            raise InputError(f"index = {shown(index)}: must be in 0..{self.total_runs - 1}",
                             field="index")
        return divmod(index, self.runs)

    def to_dict(self):
        """The spec, JSON-ready: what :attr:`spec_hash` hashes (besides the problem's
        SHA-256)."""
        return {
            "format": SPEC_FORMAT,
            "problem": {"name": self.problem.name, "path": str(Path(self.problem.path)),
                        "sha256": self.problem_sha256},
            "runs": self.runs, "seed": self.seed, "orbits": self.orbits, "j2": self.j2,
            "control_period": self.control_period, "tolerance": self.tolerance,
            "isp": self.isp, "block_size": self.block_size,
            "controller": _plain(self.controller),
            "dispersions": self.dispersions.to_dict(),
            # [key, values] pairs, in order: the key order numbers the grid's points
            # (a dict would be key-sorted by the hash and lose it)
            "sweep": [[k, list(v)] for k, v in self.sweep.items()],
        }

    @property
    def spec_hash(self):
        """SHA-256 of the canonical spec (:meth:`to_dict` without the problem's path,
        with its content hash): equal specs of equal problem files hash equal."""
        from .store import hash_spec
        return hash_spec(self.to_dict())

    def __repr__(self):
        return (f"Campaign({self.name!r}, kind={self.kind!r}, runs={self.runs}, "
                f"points={self.npoints}, seed={self.seed}, orbits={self.orbits:g}, "
                f"j2={self.j2})")

    # ------------------------------------------------------------- delegates
    def run(self, out, scheduler=None, workers=None, resume=True, progress=None, call=None):
        """Fly every run, streaming rows to a Parquet dataset in ``out``.

        See :func:`momex_opt.campaign.execute.run_campaign` (parameters, folder layout,
        resume rules).
        """
        from .execute import run_campaign
        return run_campaign(self, out, scheduler=scheduler, workers=workers, resume=resume,
                            progress=progress, call=call)

    def run_one(self, index):
        """One run alone, as its row (dict): equal to the campaign's row ``index``
        (except ``wall_time_s`` and solver timings)."""
        from .runner import run_one
        return run_one(self, index)

    def plan(self):
        """The nominal reconfiguration optimum (``kind = "trajectory"``), solved once.

        Raises
        ------
        SolveFailed
            The optimizer found no acceptable solution: a campaign cannot track it.
        """
        if self.kind != "trajectory":
            raise InputError(f"plan(): only kind = 'trajectory' has a plan, not "
                             f"{self.kind!r}", field="kind")
        if self._plan is None:
            from ..ocp import solve_reconfiguration
            sol = solve_reconfiguration(self.problem.problem, check=True)
            self._plan = {"t": sol.t, "hill": sol.hill, "alpha": sol.alpha,
                          "thrust": sol.thrust}
        return self._plan


def _plain(obj):
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    return obj
