"""Result objects print well: a one-line repr (bounded, never an array), and str is the
summary (JSON text that parses back to ``summary()``; the Certificate's summary is
already text). Also the radian guard of ``simulate`` and its progress bar."""

import json
import math

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.exceptions import InputError
from momex_opt.mpc import MPCController
from momex_opt.mpc.log import MPCLog
from momex_opt.ocp import ReconfigurationProblem, replay, solve_reconfiguration
from momex_opt.results import _clean
from momex_opt.section5 import GainSearchResult
from momex_opt.sim import PDController, simulate

ORBIT = mx.Orbit(radius=6800e3)
PAIR = mx.chain_equilibrium([1000.0, 100.0], [110.0], ORBIT, y=10.0)


def pert():
    p = np.zeros((2, 6))
    p[0, 1], p[0, 2], p[1, 0] = 0.01, 0.01, 0.01
    return p


@pytest.fixture(scope="module")
def objects():
    run = simulate(PAIR, orbits=0.5, controller=PDController(4.01 * PAIR.n ** 2),
                   perturbation=pert())
    mpc = simulate(PAIR, t_span=300.0, controller=MPCController(PAIR, 60.0, horizon=10),
                   perturbation=pert(), control_period=60.0)
    s = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], ORBIT)
    t = mx.chain_equilibrium_from_positions([1000.0, 100.0], [20.0, -200.0], ORBIT)
    sol = solve_reconfiguration(ReconfigurationProblem(s, t, ORBIT.period, intervals=20,
                                                       min_distance=5.0))
    n = PAIR.n
    return {
        "SimulationResult": run,
        "ReconfigurationSolution": sol,
        "MPCLog": mpc.controller_logs["mpc"],
        "ReplayResult": replay(sol, j2=False, tracking="none"),
        "StabilityReport": mx.stability_report(PAIR, kd=0.5 * n),
        "GainSearchResult": GainSearchResult(found=True, bracket=(3.9, 4.1),
                                             kp_crit_over_n2=4.0,
                                             trials={3.9: True, 4.1: False}),
        "Certificate": mx.certify(PAIR, 4.01 * n ** 2, 0.5 * n),
    }


NAMES = ["SimulationResult", "ReconfigurationSolution", "MPCLog", "ReplayResult",
         "StabilityReport", "GainSearchResult", "Certificate"]


@pytest.mark.parametrize("name", NAMES)
def test_repr_is_one_short_line_without_arrays(objects, name):
    text = repr(objects[name])
    assert text.startswith(f"<{name} ") and text.endswith(">")
    assert len(text) < 200 and "\n" not in text and "array(" not in text


@pytest.mark.parametrize("name", NAMES)
def test_str_is_the_summary(objects, name):
    obj = objects[name]
    summary = obj.summary()
    if isinstance(summary, str):          # Certificate.summary is already text
        assert str(obj) == summary
    else:
        # the text parses back to the summary (inf/nan spelled as write_json does)
        assert json.loads(str(obj)) == _clean(summary)


def test_repr_states_class_size_duration_and_status(objects):
    run = objects["SimulationResult"]
    assert repr(run) == (f"<SimulationResult N=2 duration={run.t[-1]:.6g} s "
                         f"status=completed>")
    sol = objects["ReconfigurationSolution"]
    assert f"N=2 duration={ORBIT.period:.6g} s K=20 status=solved" in repr(sol)
    log = objects["MPCLog"]
    assert repr(log) == f"<MPCLog steps={len(log)} fallbacks=0>" and len(log) == 5


def test_repr_of_a_large_log_stays_short():
    log = MPCLog()
    for k in range(10000):
        log.append(t=60.0 * k, solve_time=1e-3, status="solved", iterations=10,
                   fallback=False, objective=1.0, action="mpc")
    assert repr(log) == "<MPCLog steps=10000 fallbacks=0>"


# ------------------------------------------------------------ radians guard
@pytest.mark.parametrize("value", [45, -4.0, math.pi + 1e-9, 90.0])
def test_inclination_beyond_pi_is_refused_suggesting_np_radians(value):
    with pytest.raises(InputError, match=r"inclination = .* rad: \|inclination\| must be "
                                         r"<= pi.*np\.radians") as e:
        simulate(PAIR, orbits=0.01, inclination=value)
    assert e.value.field == "inclination"


def test_inclination_of_pi_and_raan_of_two_pi_are_accepted():
    r = simulate(PAIR, orbits=0.01, inclination=math.pi, raan=2 * math.pi)
    assert r.success and r.settings["inclination"] == math.pi
    # the retrograde equatorial reference: its angular momentum points along -Z (ECI)
    R, V = r.reference[0, :3], r.reference[0, 3:]
    h = np.cross(R, V)
    assert h[2] / np.linalg.norm(h) == pytest.approx(-1.0, abs=1e-12)


def test_raan_beyond_two_pi_is_refused():
    with pytest.raises(InputError, match=r"raan = 7.0 rad: .* np\.radians\(7.0\)"):
        simulate(PAIR, orbits=0.01, raan=7.0)


def test_cli_help_says_degrees():
    import contextlib
    import io

    from momex_opt.cli import build_parser
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf), pytest.raises(SystemExit):
        build_parser().parse_args(["simulate", "--help"])
    assert "--inclination-deg" in buf.getvalue() and "DEGREES" in buf.getvalue()


# ------------------------------------------------------------ progress bar
def test_progress_bar_counts_simulated_seconds(capsys, monkeypatch):
    import importlib
    # the module (momex_opt.sim.simulate the attribute is the function)
    sim_module = importlib.import_module("momex_opt.sim.simulate")
    bars = []

    def recording(*args, **kwargs):
        bars.append(_real_bar(*args, **kwargs))
        return bars[-1]

    _real_bar = sim_module.progress_bar
    monkeypatch.setattr(sim_module, "progress_bar", recording)
    r = simulate(PAIR, orbits=0.2, progress=True, control_period=60.0)
    assert "simulate" in capsys.readouterr().err
    # one bar over the simulated seconds, advanced step by step to the end of the run
    (bar,) = bars
    assert bar.total == r.t[-1] == 0.2 * ORBIT.period
    assert bar.n == pytest.approx(bar.total, rel=1e-12)
    simulate(PAIR, orbits=0.2, progress=False)
    assert capsys.readouterr().err == ""
    with pytest.raises(InputError, match="progress = 'yes': must be True or False"):
        simulate(PAIR, orbits=0.2, progress="yes")


def test_solution_headline_is_one_line(objects):
    sol = objects["ReconfigurationSolution"]
    text = sol.headline()
    assert "\n" not in text and text.startswith("ReconfigurationSolution(solved, objective ")
    assert f"{sol.iterations} subproblems" in text and f"{sol.objective:.6g} kg m/s" in text
