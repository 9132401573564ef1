"""Campaigns without Dask (issue 12): spec validation, per-run streams and their
distributions, dispersed equilibria, the noise wrapper, failing runs as rows, the
Parquet folder (resume, refusals), the Wilson interval, the CLI.

References: numpy's own SeedSequence.spawn (streams), scipy.stats.kstest (the
distributions), Eq. (17)-(18) written out for two craft (dispersed pairs),
scipy.stats.binomtest(...).proportion_ci(method="wilson") (intervals), and rows
recomputed alone or by an uninterrupted run (resume).
"""

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

import momex_opt as mx
from momex_opt.campaign import (TIMING_COLUMNS, Campaign, CampaignResult, Dispersions,
                                NoisyController, disperse, draw_inputs, input_stream,
                                noise_stream, run_stream, wilson_interval)
from momex_opt.campaign import store
from momex_opt.cli import main
from momex_opt.exceptions import InputError, ProblemFileError
from momex_opt.sim import Command, Controller

ROOT = Path(__file__).resolve().parents[1]
EQ45 = ROOT / "problems" / "eq45_two_craft.toml"
CAMPAIGNS = ROOT / "problems" / "campaigns"

DISP = {"initial_sigma": [0.01, 0.01, 0.01, 1e-5, 1e-5, 1e-5], "mass_rel_sigma": 0.02,
        "separation_rel_sigma": 0.01, "inclination_deg": [30.0, 60.0],
        "alpha_noise_rel": 0.01, "alpha_bias_rel": 0.005, "thrust_noise_rel": 0.05}


def small(runs=6, **kw):
    """A fast campaign: the Eq. (45) pair, 0.2 orbit, PD held every 20 s, all dispersions."""
    args = dict(problem=EQ45, runs=runs, seed=7, orbits=0.2, j2=True,
                controller={"kind": "pd", "kp_n2": 6.0, "kd_n": 1.0}, dispersions=DISP,
                control_period=20.0, tolerance=1.0, isp=220.0, block_size=2)
    args.update(kw)
    return Campaign(**args)


def compared(table):
    """The columns compared bit for bit: all but the wall-clock timings."""
    return table.select([c for c in table.column_names if c not in TIMING_COLUMNS])


# ------------------------------------------------------------------------- spec
def write(tmp_path, text, name="c.toml"):
    p = tmp_path / name
    p.write_text(text.replace("PROBLEM", str(EQ45)), encoding="utf-8")
    return p


GOOD = """
[campaign]
problem = "PROBLEM"
runs = 4
seed = 1
orbits = 1.0
j2 = true

[controller]
kind = "pd"
kp_n2 = 5.0

[dispersions]
initial_sigma = [0.01, 0.01, 0.01, 1e-5, 1e-5, 1e-5]
"""


def test_good_file_loads_with_si_settings(tmp_path):
    c = Campaign.from_toml(write(tmp_path, GOOD))
    n = c.nominal_equilibrium.n
    assert c.total_runs == 4 and c.kind == "pd"
    assert c.settings[0]["kp"] == pytest.approx(5.0 * n**2, rel=1e-15)
    assert c.dispersions.initial_sigma == (0.01, 0.01, 0.01, 1e-5, 1e-5, 1e-5)


@pytest.mark.parametrize("old, new, field", [
    ("runs = 4", "runs = 0", "campaign.runs"),
    ("runs = 4", "runs = -3", "campaign.runs"),
    ("seed = 1", "seed = 1\nrunz = 3", "campaign.runz"),
    ("kp_n2 = 5.0", "kp_n2 = 5.0\ngain = 2", "controller.gain"),
    ("[dispersions]", "[dispersions]\nmass_sigma = 0.1", "dispersions.mass_sigma"),
    ("1e-5, 1e-5, 1e-5]", "1e-5, 1e-5, -1e-5]", "dispersions.initial_sigma[5]"),
    ("1e-5, 1e-5, 1e-5]", "1e-5, 1e-5]", "dispersions.initial_sigma"),
    ("[dispersions]", "[dispersions]\nmass_rel_sigma = -0.01", "dispersions.mass_rel_sigma"),
    ("[dispersions]", "[dispersions]\ninclination_deg = [60.0, 30.0]",
     "dispersions.inclination_deg"),
    ('kind = "pd"', 'kind = "lqg"', "controller.kind"),
    ("kp_n2 = 5.0", "kp_n2 = -5.0", "controller.kp_n2"),
    ("kp_n2 = 5.0", "", "controller.kp_n2"),
    ("orbits = 1.0", "orbits = 0.0", "campaign.orbits"),
    ("j2 = true", 'j2 = "yes"', "campaign.j2"),
    ("[dispersions]", "[sweep]\nhorizon = [10]\n[dispersions]", "sweep.horizon"),
    ("[dispersions]", "[sweep]\nkp_n2 = [4.0]\n[dispersions]", "sweep.kp_n2"),
    ("[dispersions]", "[dispersions]\nalpha_noise_rel = 0.01", "dispersions.noise_period"),
    ("[dispersions]", "[extras]\na = 1\n[dispersions]", ".extras"),
])
def test_bad_spec_is_a_clear_error(tmp_path, old, new, field):
    assert old in GOOD
    path = write(tmp_path, GOOD.replace(old, new, 1))
    with pytest.raises(ProblemFileError) as e:
        Campaign.from_toml(path)
    assert str(e.value).startswith(f"{path}: ")
    assert field.lstrip(".") in str(e.value)
    assert e.value.field.lstrip(".") == field.lstrip(".")


def test_missing_problem_file_is_named(tmp_path):
    path = write(tmp_path, GOOD.replace("PROBLEM", "no_such_problem.toml"))
    with pytest.raises(ProblemFileError, match=r"campaign\.problem.*no_such_problem\.toml.*"
                                               r"no such problem file"):
        Campaign.from_toml(path)


def test_problem_is_relative_to_the_campaign_file(tmp_path):
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "p.toml").write_text(EQ45.read_text())
    c = Campaign.from_toml(write(tmp_path, GOOD.replace("PROBLEM", "sub/p.toml")))
    assert c.problem.path == tmp_path / "sub" / "p.toml"


def test_python_api_errors_name_the_field():
    with pytest.raises(InputError, match=r"runs = 0: must be >= 1") as e:
        small(runs=0)
    assert e.value.field == "runs"
    with pytest.raises(InputError, match=r"initial_sigma\[2\] = -1.0: must be >= 0"):
        Dispersions(initial_sigma=[0, 0, -1, 0, 0, 0])
    with pytest.raises(InputError, match="no such problem file"):
        small(problem=ROOT / "problems" / "missing.toml")
    with pytest.raises(InputError, match="unknown dispersion"):
        small(dispersions={"mass_sigma": 0.1})


def test_shipped_campaign_files_load():
    files = sorted(CAMPAIGNS.glob("*.toml"))
    assert len(files) >= 3
    for f in files:
        c = Campaign.from_toml(f)
        assert c.total_runs >= 1 and c.spec_hash == Campaign.from_toml(f).spec_hash


def test_spec_hash_follows_the_spec_not_the_object():
    a, b = small(), small()
    assert a.spec_hash == b.spec_hash
    assert small(seed=8).spec_hash != a.spec_hash
    assert small(runs=7).spec_hash != a.spec_hash


# ---------------------------------------------------------------------- streams
def test_streams_are_numpy_spawned_children():
    seed, runs = 2024, 50
    children = np.random.SeedSequence(seed).spawn(runs)
    for s in (0, 17, 49):
        assert np.array_equal(run_stream(seed, s).generate_state(8),
                              children[s].generate_state(8))
        grand = children[s].spawn(2)
        assert np.array_equal(input_stream(seed, s).generate_state(8), grand[0].generate_state(8))
        assert np.array_equal(noise_stream(seed, s).generate_state(8), grand[1].generate_state(8))


def test_draws_follow_the_documented_order():
    c = small(runs=5)
    eq = c.nominal_equilibrium
    got = draw_inputs(c, 3)
    rng = np.random.default_rng(np.random.SeedSequence(7).spawn(5)[3].spawn(2)[0])
    e0, em, es, u, eb = (rng.standard_normal((2, 6)), rng.standard_normal(2),
                         rng.standard_normal(1), rng.random(), rng.standard_normal(1))
    assert np.array_equal(got.initial, e0 * np.array(DISP["initial_sigma"]))
    assert np.array_equal(got.masses, eq.masses * (1 + 0.02 * em))
    assert np.array_equal(got.separations, np.array([110.0]) * (1 + 0.01 * es))
    assert got.inclination == math.radians(30.0 + 30.0 * u)
    assert np.array_equal(got.alpha_bias, 0.005 * eb)


def test_dispersion_distributions_fit():
    # 4000 draws from the per-run streams against the laws of the spec (Kolmogorov-
    # Smirnov; the seed is fixed, so the p-values are too: a threshold of 1e-3 fails
    # a correct sampler one time in a thousand seeds, a wrong law every time)
    c = small(runs=4000)
    eq = c.nominal_equilibrium
    d = [draw_inputs(c, s) for s in range(c.runs)]
    sig = np.array(DISP["initial_sigma"])
    init = np.array([x.initial for x in d])                    # (R, 2, 6)
    for i in range(2):
        for k in range(6):
            assert stats.kstest(init[:, i, k] / sig[k], "norm").pvalue > 1e-3
    masses = np.array([x.masses for x in d])
    for i in range(2):
        assert stats.kstest(masses[:, i], "norm", args=(eq.masses[i],
                                                        0.02 * eq.masses[i])).pvalue > 1e-3
    seps = np.array([x.separations[0] for x in d])
    assert stats.kstest(seps, "norm", args=(110.0, 1.1)).pvalue > 1e-3
    inc = np.degrees([x.inclination for x in d])
    assert stats.kstest(inc, "uniform", args=(30.0, 30.0)).pvalue > 1e-3
    bias = np.array([x.alpha_bias[0] for x in d])
    assert stats.kstest(bias, "norm", args=(0.0, 0.005)).pvalue > 1e-3
    # independent across runs and across inputs: correlations within 4 standard errors
    se = 1 / math.sqrt(c.runs)
    assert abs(np.corrcoef(init[:-1, 0, 0], init[1:, 0, 0])[0, 1]) < 4 * se
    assert abs(np.corrcoef(masses[:, 0], seps)[0, 1]) < 4 * se
    # a chi-square on the inclination's deciles as a second test
    counts, _ = np.histogram(inc, bins=np.linspace(30, 60, 11))
    assert stats.chisquare(counts).pvalue > 1e-3


# ------------------------------------------------------------------- formations
def test_dispersed_pair_is_the_eq18_equilibrium():
    eq = small().nominal_equilibrium
    n2 = eq.n**2
    m, d = np.array([990.0, 101.5]), np.array([112.0])
    new = disperse(eq, m, d)
    # Eq. (17)-(18) for two craft, by hand: centre of mass on the reference,
    # z1 = m2 d / (m1 + m2), z2 = z1 - d, alpha = n^2 m1 z1
    z1 = m[1] * d[0] / m.sum()
    assert new.positions[:, 2] == pytest.approx([z1, z1 - d[0]], rel=1e-14)
    assert new.positions[:, 1] == pytest.approx([10.0, 10.0])
    assert new.alpha == pytest.approx([n2 * m[0] * z1], rel=1e-13)
    # undispersed, it is the problem's own equilibrium
    same = disperse(eq, eq.masses, eq.separations)
    assert np.allclose(same.positions, eq.positions, rtol=0, atol=1e-12)
    assert np.allclose(same.alpha, eq.alpha, rtol=1e-13, atol=0)


POSITIONS = """source = "test: two pairs and an along-track link that carries no force"
[orbit]
radius = 6800e3
[formation]
kind = "positions"
masses = [100.0, 100.0, 100.0, 100.0]
positions = [[0.0, 0.0, 10.0], [0.0, 0.0, -10.0], [0.0, 20.0, 10.0], [0.0, 20.0, -10.0]]
links = [[0, 1], [2, 3], [0, 2]]
"""


def test_dispersion_needs_z_axis_chains(tmp_path):
    p = tmp_path / "positions.toml"
    p.write_text(POSITIONS)
    with pytest.raises(InputError, match="z-axis chains") as e:
        Campaign(problem=p, runs=1, seed=0, orbits=1, controller={"kind": "pd", "kp_n2": 5},
                 dispersions={"mass_rel_sigma": 0.01})
    assert e.value.field == "separation_rel_sigma"
    # without mass or length dispersion the same formation is fine
    assert Campaign(problem=p, runs=1, seed=0, orbits=1, controller={
        "kind": "pd", "kp_n2": 5}, dispersions={"initial_sigma": [0.01] * 6}).total_runs == 1
    # five chains of five are z-axis chains: their masses can be dispersed
    c = Campaign(problem=ROOT / "problems" / "fig3_five_chains.toml", runs=1, seed=0,
                 orbits=1, controller={"kind": "pd", "kp_n2": 5},
                 dispersions={"mass_rel_sigma": 0.01, "separation_rel_sigma": 0.01})
    d = draw_inputs(c, 0)
    new = disperse(c.nominal_equilibrium, d.masses, d.separations)
    assert np.allclose(new.separations, d.separations, rtol=1e-12)
    assert np.abs(new.residual()).max() < 1e-12


# ----------------------------------------------------------------- noise wrapper
class Fixed(Controller):
    def __init__(self, thrust, alpha):
        self.thrust, self.alpha = thrust, alpha

    def command(self, t, hill):
        return Command(thrust=self.thrust, alpha=self.alpha)


def test_noise_wrapper_statistics_and_purity():
    eq = small().nominal_equilibrium
    thrust = np.array([[1e-5, -2e-5, 3e-6], [4e-6, 5e-6, -6e-6]])
    alpha = np.array([0.02])
    ss = noise_stream(3, 0)
    w = NoisyController(Fixed(thrust, alpha), ss, period=10.0, alpha_noise_rel=0.01,
                        alpha_bias=0.003, thrust_noise_rel=0.05)
    w.setup(mx.SimContext(equilibrium=eq, n=eq.n))
    hill = np.zeros((2, 6))
    K = 3000
    cmds = [w.command(10.0 * k + 2.5, hill) for k in range(K)]
    fa = np.array([c.alpha[0] / alpha[0] for c in cmds]) - 1.0 - 0.003
    ft = np.array([c.thrust / thrust for c in cmds]) - 1.0
    assert stats.kstest(fa / 0.01, "norm").pvalue > 1e-3
    assert stats.kstest(ft.ravel() / 0.05, "norm").pvalue > 1e-3
    # pure in t: the same time, the same command; within a period, the same noise
    again = w.command(10.0 * 123 + 2.5, hill)
    assert np.array_equal(again.thrust, cmds[123].thrust)
    assert np.array_equal(w.command(10.0 * 123 + 9.0, hill).alpha, cmds[123].alpha)
    # a sample exactly on a period boundary belongs to the new period
    assert np.array_equal(w.command(10.0 * 124, hill).alpha, cmds[124].alpha)
    # a fresh setup replays the same noise (a run recomputed alone)
    w2 = NoisyController(Fixed(thrust, alpha), noise_stream(3, 0), period=10.0,
                         alpha_noise_rel=0.01, alpha_bias=0.003, thrust_noise_rel=0.05)
    w2.setup(mx.SimContext(equilibrium=eq, n=eq.n))
    assert np.array_equal(w2.command(10.0 * 2000 + 1, hill).thrust, cmds[2000].thrust)
    # no forces from the inner law: the noise acts on the nominal ones
    w3 = NoisyController(Fixed(None, None), ss, period=10.0, alpha_bias=0.01)
    w3.setup(mx.SimContext(equilibrium=eq, n=eq.n))
    c3 = w3.command(0.0, hill)
    assert c3.thrust is None and c3.alpha == pytest.approx(eq.alpha * 1.01, rel=1e-15)


# -------------------------------------------------------------------- runs, rows
def test_run_rows_match_the_simulation_done_by_hand():
    # no actuator noise: the row is the simulation of the drawn inputs, redone here
    c = small(runs=3, dispersions={**DISP, "alpha_noise_rel": 0.0, "thrust_noise_rel": 0.0,
                                   "alpha_bias_rel": 0.0}, orbits=0.3)
    row = c.run_one(2)
    d = draw_inputs(c, 2)
    eq = disperse(c.nominal_equilibrium, d.masses, d.separations)
    n = eq.n
    res = mx.simulate(eq, orbits=0.3, controller=mx.PDController(6.0 * n**2, 1.0 * n),
                      j2=True, perturbation=d.initial, inclination=d.inclination,
                      control_period=20.0, isp=220.0)
    dev = res.hill[:, :, :3] - eq.positions
    assert row["status"] == "completed" and row["success"]
    assert row["max_inplane_dev_m"] == np.hypot(dev[..., 0], dev[..., 1]).max()
    assert row["max_abs_dev_z_m"] == np.abs(dev[..., 2]).max()
    assert row["delta_v_m_s_1"] == res.delta_v[1]
    assert row["propellant_kg_0"] == res.propellant[0]
    assert row["final_dev_x_m_1"] == dev[-1, 1, 0]
    assert row["min_pair_distance_m"] == min(np.linalg.norm(h[0, :3] - h[1, :3])
                                             for h in res.hill)
    assert row["within_tolerance"] == (row["max_inplane_dev_m"] <= 1.0)
    assert row["mass_kg_1"] == d.masses[1] and row["inclination_deg"] == math.degrees(
        d.inclination)


def test_failing_runs_are_rows(tmp_path, monkeypatch):
    # a mass drawn <= 0 has no equilibrium: find such a sample from the draws themselves
    c = small(runs=400, dispersions={**DISP, "mass_rel_sigma": 0.5})
    bad = next(s for s in range(c.runs) if (draw_inputs(c, s).masses <= 0).any())
    row = c.run_one(bad)
    assert row["status"] == "no_equilibrium" and not row["success"]
    assert "mass" in row["message"] and math.isnan(row["max_inplane_dev_m"])
    assert row["within_tolerance"] is False
    # a draw whose z rates close the 110 m gap faster than the orbit can turn them
    # (relative amplitude |dvz| / n > 110 m): the simulation stops on the collision
    c = small(runs=200, orbits=0.5, control_period=None,
              dispersions={"initial_sigma": [0.0] * 5 + [0.2]})
    n = c.nominal_equilibrium.n
    close = next(s for s in range(c.runs) if
                 (draw_inputs(c, s).initial[0, 5] - draw_inputs(c, s).initial[1, 5]) < -3 * 110 * n)
    row = c.run_one(close)
    assert row["status"] == "collision" and not row["success"]
    assert row["duration_s"] < 0.5 * c.nominal_equilibrium.orbit.period
    assert row["min_pair_distance_m"] == pytest.approx(0.1, abs=1e-6)   # collision_distance
    # an exception inside a run: a row with the message, and the campaign completes
    import momex_opt.campaign.runner as runner
    real = runner.simulate

    def flaky(eq, **kw):
        if kw["inclination"] == draw_inputs(c2, 1).inclination:
            raise RuntimeError("boom")
        return real(eq, **kw)

    c2 = small(runs=3)
    monkeypatch.setattr(runner, "simulate", flaky)
    res = c2.run(tmp_path / "out", workers=1, progress=False)
    df = res.to_pandas()
    assert df["status"].tolist() == ["completed", "error", "completed"]
    assert df.loc[1, "message"] == "RuntimeError: boom"


def test_mpc_run_counts_its_steps():
    c = Campaign(problem=EQ45, runs=1, seed=3, orbits=0.25, j2=True,
                 controller={"kind": "mpc", "dt": 60.0, "horizon": 10},
                 dispersions={"initial_sigma": [0.01] * 3 + [1e-5] * 3,
                              "alpha_noise_rel": 0.01, "thrust_noise_rel": 0.02})
    row = c.run_one(0)
    T = 0.25 * c.nominal_equilibrium.orbit.period
    assert row["status"] == "completed"
    assert row["mpc_steps"] == math.ceil(T / 60.0)       # one QP per control period
    assert row["mpc_fallbacks"] == 0 and row["mpc_solve_time_median_s"] > 0


def test_sweep_points_share_their_draws():
    c = small(runs=2, controller={"kind": "pd", "kd_n": 1.0}, sweep={"kp_n2": [5.0, 8.0]})
    assert c.total_runs == 4 and [p["kp_n2"] for p in c.points] == [5.0, 8.0]
    n2 = c.nominal_equilibrium.n**2
    assert [s["kp"] for s in c.settings] == [5.0 * n2, 8.0 * n2]
    a, b = c.run_one(1), c.run_one(3)            # sample 1 at both points
    assert (a["point"], a["sample"], b["point"], b["sample"]) == (0, 1, 1, 1)
    inputs = [k for k in a if k.startswith(("init_", "mass_", "separation_", "inclination",
                                            "alpha_bias"))]
    assert all(a[k] == b[k] for k in inputs)
    assert a["sweep_kp_n2"] == 5.0 and b["sweep_kp_n2"] == 8.0
    assert a["max_inplane_dev_m"] != b["max_inplane_dev_m"]


# ------------------------------------------------------------- folder, resume
def test_run_alone_matches_its_row_and_resume_recomputes_nothing(tmp_path, monkeypatch):
    c = small(runs=7)                     # blocks of 2: 0-1, 2-3, 4-5, 6
    full = c.run(tmp_path / "full", workers=1, progress=False)
    assert full.finished and full.nrows == 7
    names = sorted(p.name for p in (tmp_path / "full" / "data").iterdir())
    assert names == [store.block_name(b) for b in range(4)]
    df = full.to_pandas()
    alone = c.run_one(5)
    for k, v in alone.items():
        if k not in TIMING_COLUMNS:
            assert df.loc[5, k] == v or (isinstance(v, float) and math.isnan(v)
                                         and math.isnan(df.loc[5, k])), k
    # interrupted after two blocks: a KeyboardInterrupt from inside the loop
    real, calls = store.write_block, []

    def stop_after_two(*a, **kw):
        if len(calls) == 2:
            raise KeyboardInterrupt
        calls.append(a[2])
        return real(*a, **kw)

    monkeypatch.setattr(store, "write_block", stop_after_two)
    with pytest.raises(KeyboardInterrupt):
        c.run(tmp_path / "cut", workers=1, progress=False)
    monkeypatch.setattr(store, "write_block", real)
    cut = tmp_path / "cut"
    assert not (cut / "manifest.json").exists()
    kept = {p.name: (p.stat().st_ino, p.read_bytes()) for p in (cut / "data").iterdir()}
    assert sorted(kept) == [store.block_name(0), store.block_name(1)]
    # a killed write leaves a hidden temporary: ignored, then cleaned up
    (cut / "data" / ".block-000002.parquet.x1y2.tmp").write_bytes(b"half a file")
    with pytest.raises(InputError, match="unfinished"):
        c.run(cut, workers=1, resume=False)
    done = c.run(cut, workers=1, progress=False)
    assert done.manifest["runs_resumed"] == 4 and done.manifest["runs_this_session"] == 3
    for name, (ino, data) in kept.items():      # the finished blocks were not rewritten
        p = cut / "data" / name
        assert p.stat().st_ino == ino and p.read_bytes() == data
    assert not list((cut / "data").glob(".*"))
    assert compared(done.table).equals(compared(full.table))


def test_finished_and_foreign_folders_are_never_overwritten(tmp_path):
    c = small(runs=2)
    out = tmp_path / "out"
    c.run(out, workers=1, progress=False)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    again = c.run(out, workers=1, progress=False)
    assert again.already_finished and again.nrows == 2
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    with pytest.raises(InputError, match="another campaign"):
        small(runs=2, seed=99).run(out, workers=1)
    foreign = tmp_path / "mine"
    foreign.mkdir()
    (foreign / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="not a campaign folder"):
        c.run(foreign, workers=1)
    assert (foreign / "notes.txt").read_text() == "mine"
    with pytest.raises(InputError, match="workers = 0"):
        c.run(tmp_path / "w", workers=0)


def test_killed_process_resumes_to_the_same_table(tmp_path):
    # a real kill (SIGKILL) of a serial campaign after its first block file appears
    spec = dict(runs=24, block_size=2, orbits=0.3)
    script = (f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r})\n"
              f"from test_campaign import small\n"
              f"small(**{spec!r}).run({str(tmp_path / 'killed')!r}, workers=1, "
              f"progress=False)\n")
    proc = subprocess.Popen([sys.executable, "-c", script])
    data = tmp_path / "killed" / "data"
    deadline = time.time() + 120
    while time.time() < deadline and not (data.is_dir() and list(data.glob("block-*"))):
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    present = len(list(data.glob("block-*.parquet")))
    assert 1 <= present < 12, "the kill came too late to test a resume"
    resumed = small(**spec).run(tmp_path / "killed", workers=1, progress=False)
    assert resumed.manifest["runs_resumed"] == 2 * present
    whole = small(**spec).run(tmp_path / "whole", workers=1, progress=False)
    assert compared(resumed.table).equals(compared(whole.table))


# ---------------------------------------------------------------- statistics
@pytest.mark.parametrize("k, n, conf", [(0, 10, 0.95), (10, 10, 0.95), (3, 17, 0.9),
                                        (97, 100, 0.99), (1, 1, 0.5), (250, 1000, 0.95)])
def test_wilson_interval_matches_scipy(k, n, conf):
    ref = stats.binomtest(k, n).proportion_ci(confidence_level=conf, method="wilson")
    lo, hi = wilson_interval(k, n, conf)
    assert lo == pytest.approx(ref.low, abs=1e-12) and hi == pytest.approx(ref.high, abs=1e-12)


def test_wilson_interval_refuses_bad_counts():
    for k, n in ((3, 2), (-1, 5), (0, 0)):
        with pytest.raises(InputError):
            wilson_interval(k, n)
    with pytest.raises(InputError, match="confidence"):
        wilson_interval(1, 2, 1.0)


def test_result_statistics_and_plots(tmp_path):
    c = small(runs=4, controller={"kind": "pd", "kd_n": 1.0}, sweep={"kp_n2": [5.0, 9.0]})
    res = c.run(tmp_path / "out", workers=1, progress=False)
    df = res.to_pandas()
    assert len(df) == 8 and df["run"].tolist() == list(range(8))
    thr = float(df["max_inplane_dev_m"].median())
    probs = res.probability(below=thr)
    for p in probs:
        g = df[df["point"] == p["point"]]
        k = int((g["success"] & (g["max_inplane_dev_m"] <= thr)).sum())
        ref = stats.binomtest(k, len(g)).proportion_ci(method="wilson")
        assert (p["k"], p["n"]) == (k, 4) and p["low"] == pytest.approx(ref.low, abs=1e-12)
    s = res.summary()
    assert [e["kp_n2"] for e in s] == [5.0, 9.0]
    g0 = df[df["point"] == 0]
    assert s[0]["max_inplane_dev_m"]["median"] == float(np.median(g0["max_inplane_dev_m"]))
    assert s[0]["delta_v_total_m_s"]["mean"] == pytest.approx(
        float((g0["delta_v_m_s_0"] + g0["delta_v_m_s_1"]).mean()), rel=1e-14)
    fig = res.plot_ecdf(threshold=thr)
    line = fig.axes[0].lines[0]
    assert np.array_equal(line.get_xdata(), np.sort(g0["max_inplane_dev_m"]))
    assert np.array_equal(line.get_ydata(), np.arange(1, 5) / 4)
    paths = res.save_plots(threshold=thr)
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in paths)
    with pytest.raises(FileExistsError):
        res.save_plots()


# ----------------------------------------------------------------------- CLI
def test_cli_campaign_runs_then_says_finished(tmp_path, capsys):
    out = tmp_path / "cli"
    src = (CAMPAIGNS / "eq45_pd_smoke.toml").read_text()
    f = tmp_path / "smoke.toml"
    f.write_text(src.replace('"../eq45_two_craft.toml"', f'"{EQ45}"')
                 .replace("runs = 8", "runs = 2").replace("orbits = 1.0", "orbits = 0.1"))
    assert main(["campaign", str(f), "--workers", "1", "--out", str(out), "--quiet"]) == 0
    from momex_opt import progress as pg
    assert pg._OVERRIDE is None           # --quiet is this call's, not the process's
    text = capsys.readouterr().out
    assert "P(max in-plane dev <= 1 m)" in text and f"wrote {out}" in text
    assert (out / "summary.json").is_file() and (out / "ecdf.png").is_file()
    assert main(["campaign", str(f), "--workers", "1", "--out", str(out), "--quiet"]) == 0
    assert "finished already" in capsys.readouterr().out
    assert main(["campaign", str(f), "--workers", "0", "--out", str(tmp_path / "x")]) == 2
    assert "--workers 0" in capsys.readouterr().err
    assert main(["campaign", str(tmp_path / "none.toml")]) == 2


def test_trajectory_campaign_tracks_the_nominal_optimum(tmp_path):
    # the undispersed run is replay() of the same optimum (same default gains and
    # control period: the plan's interval); 40 intervals keep the solve short
    src = (ROOT / "problems" / "reconfiguration" / "reconf_eq45_pair.toml").read_text()
    f = tmp_path / "reconf.toml"
    f.write_text(src.replace("intervals = 200", "intervals = 40"))
    c = Campaign(problem=f, runs=2, seed=5, orbits=1.0, j2=True,
                 controller={"kind": "trajectory"},
                 dispersions={"initial_sigma": [0.0] * 6})
    row = c.run_one(0)
    sol = mx.solve_reconfiguration(c.problem.problem)
    flown = mx.replay(sol, j2=True)
    sim = flown.simulation
    ctrl = mx.TrajectoryController(sol.t, sol.hill, sol.alpha, sol.thrust)
    ctrl.setup(mx.SimContext(equilibrium=c.nominal_equilibrium, n=c.nominal_equilibrium.n))
    ref = np.array([ctrl.reference(t)[0] for t in sim.t])
    dev = sim.hill[:, :, :3] - ref
    assert row["status"] == "completed"
    assert row["max_inplane_dev_m"] == pytest.approx(
        np.hypot(dev[..., 0], dev[..., 1]).max(), rel=1e-6)
    assert row["final_dev_z_m_1"] == pytest.approx(dev[-1, 1, 2], rel=1e-6, abs=1e-9)
    assert row["delta_v_m_s_0"] == pytest.approx(sim.delta_v[0], rel=1e-6)
    # a reconfiguration campaign needs a reconfiguration file
    with pytest.raises(InputError, match="reconfiguration file"):
        Campaign(problem=EQ45, runs=1, seed=0, orbits=1, controller={"kind": "trajectory"})


def test_cli_sigint_then_resume(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text(f"""
[campaign]
problem = "{EQ45}"
runs = 30
seed = 4
orbits = 0.3
j2 = true
control_period = 20.0
block_size = 2

[controller]
kind = "pd"
kp_n2 = 6.0
kd_n = 1.0

[dispersions]
initial_sigma = [0.01, 0.01, 0.01, 1e-5, 1e-5, 1e-5]
alpha_noise_rel = 0.01
""")
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "momex_opt.cli", "campaign", str(f), "--workers", "1",
           "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and not list((out / "data").glob("block-*")):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGINT
    assert "--resume" in err and not (out / "manifest.json").exists()
    kept = len(list((out / "data").glob("block-*")))
    assert 1 <= kept < 15
    again = subprocess.run(cmd, capture_output=True, text=True)
    assert again.returncode == 2 and "unfinished" in again.stderr      # no --resume
    done = subprocess.run(cmd + ["--resume"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    res = CampaignResult(out)
    assert res.finished and res.nrows == 30 and res.manifest["runs_resumed"] == 2 * kept


def test_public_campaign_names_are_documented():
    import inspect

    import momex_opt.campaign as mc
    for name in mc.__all__:
        if name.isupper():
            continue
        obj = getattr(mc, name)
        doc = inspect.getdoc(obj)
        assert doc and len(doc) > 20, name
        if inspect.isfunction(obj) and len(inspect.signature(obj).parameters) > 2:
            assert "Parameters" in doc, name


def test_cli_campaign_exits_1_when_runs_raise(tmp_path, capsys, monkeypatch):
    # an exception inside a run is a fault, not a flight outcome: the folder and the
    # summary are still written, and the exit status says the figures are incomplete
    import momex_opt.campaign.runner as runner
    src = (CAMPAIGNS / "eq45_pd_smoke.toml").read_text()
    f = tmp_path / "smoke.toml"
    f.write_text(src.replace('"../eq45_two_craft.toml"', f'"{EQ45}"')
                 .replace("runs = 8", "runs = 3").replace("orbits = 1.0", "orbits = 0.1"))
    real = runner.simulate
    calls = []

    def flaky(eq, **kw):
        calls.append(kw["inclination"])
        if len(calls) in (2, 3):
            raise RuntimeError(f"boom {len(calls)}")
        return real(eq, **kw)

    monkeypatch.setattr(runner, "simulate", flaky)
    out = tmp_path / "cli"
    assert main(["campaign", str(f), "--workers", "1", "--out", str(out), "--quiet"]) == 1
    cap = capsys.readouterr()
    assert "2 of 3 runs of the campaign raised an error" in cap.err
    assert "the first, run 1: RuntimeError: boom 2" in cap.err and str(out) in cap.err
    assert (out / "summary.json").is_file() and f"wrote {out}" in cap.out
    # read back finished: the same verdict, nothing run again
    assert main(["campaign", str(f), "--workers", "1", "--out", str(out), "--quiet"]) == 1
    assert len(calls) == 3 and "finished already" in capsys.readouterr().out
    # every run fine: 0 (the smoke campaign's runs complete)
    monkeypatch.setattr(runner, "simulate", real)
    assert main(["campaign", str(f), "--workers", "1", "--out", str(tmp_path / "ok"),
                 "--quiet"]) == 0


def test_campaign_errors_of_a_folder_without_rows_is_0(capsys):
    # no row written (nothing ran): no run raised, so nothing to report
    from types import SimpleNamespace
    from momex_opt.cli import _campaign_errors
    assert _campaign_errors(SimpleNamespace(table=None), "out") == 0
    assert capsys.readouterr().err == ""
