"""simulate(): agreement with closed forms and linear models, precision, input checks."""

import numpy as np
import pytest
import scipy.linalg

from momex_opt import (Equilibrium, InputError, Orbit, SolveFailed, chain_equilibrium,
                       inplane_matrices, outofplane_matrices)
from momex_opt.sim import (Command, ConstantAlpha, Controller, PDController,
                           ReconfigurationController, SimStatus, simulate)
from momex_opt.section5 import eq45_case

ORBIT = Orbit(radius=6800e3)
N_ = ORBIT.n


def cw_closed_form(t, s0, n):
    """Clohessy-Wiltshire solution for Eq. (1) with no force (x radial, y along-track).

    Reference: Vallado, *Fundamentals of Astrodynamics*, Eq. 6-66 (same axes and signs
    as the paper's Eq. 1: x'' - 2n y' - 3n^2 x = 0, y'' + 2n x' = 0, z'' + n^2 z = 0).
    """
    x0, y0, z0, u0, v0, w0 = s0
    c, s = np.cos(n * t), np.sin(n * t)
    x = (4 - 3 * c) * x0 + s / n * u0 + 2 / n * (1 - c) * v0
    y = 6 * (s - n * t) * x0 + y0 - 2 / n * (1 - c) * u0 + (4 * s - 3 * n * t) / n * v0
    z = z0 * c + w0 / n * s
    return np.column_stack([x, y, z])


def single_satellite():
    return chain_equilibrium([100.0], [], ORBIT)


def test_cw_closed_form_alpha_zero_no_j2():
    eq = single_satellite()
    direction = np.array([1.0, -2.0, 1.5, 1e-3, -2e-3, 5e-4])
    errs = []
    for scale in (10.0, 20.0):
        s0 = scale * direction
        r = simulate(eq, orbits=1, j2=False, perturbation=s0[None, :])
        cw = cw_closed_form(r.t, s0, N_)
        errs.append(np.abs(r.hill[:, 0, :3] - cw).max())
    # CW neglects terms of relative size |r|/R ~ 1e-5: error ~1e-4 of the motion
    assert errs[0] < 1e-3 * 10
    # the neglected terms are quadratic: doubling the offsets quadruples the error
    assert 3.5 < errs[1] / errs[0] < 4.5


def test_linear_model_agreement_quadratic():
    # Linear models of momex_opt.linear (Eq. 29 and 21) vs the nonlinear simulation,
    # about the Eq. (45) equilibrium with PD feedback, no J2, for 1 orbit.
    eq, p46 = eq45_case(ORBIT)
    kp, kd = 8.0 * N_**2, 0.2 * N_
    ctrl = PDController(kp, kd)
    direction = p46 / 0.01          # 1 m in the Eq. (46) directions
    direction[1, 4] = 1e-3          # plus a rate
    base = simulate(eq, orbits=1, controller=ctrl, j2=False, samples_per_orbit=20)
    Ai, _ = inplane_matrices(eq, kp, kd)
    Ao, _ = outofplane_matrices(eq)
    errs = []
    for eps in (0.5, 1.0, 2.0):
        p = eps * direction
        r = simulate(eq, orbits=1, controller=ctrl, j2=False, perturbation=p,
                     samples_per_orbit=20)
        d = r.hill - base.hill                       # response to the perturbation
        xi0 = np.concatenate([p[:, [0, 1]].ravel(), p[:, [3, 4]].ravel()])
        xo0 = np.concatenate([p[:, 2], p[:, 5]])
        err = 0.0
        for k, t in enumerate(r.t):
            xi = scipy.linalg.expm(Ai * t) @ xi0
            xo = scipy.linalg.expm(Ao * t) @ xo0
            lin = np.column_stack([xi[0:4:2], xi[1:4:2], xo[:2]])
            err = max(err, np.abs(d[k, :, :3] - lin).max())
        errs.append(err)
    # relative error ~ eps / d (d = 110 m): small, and quadrupling per doubling
    assert errs[1] < 0.05 * 1.0
    for a, b in zip(errs, errs[1:]):
        assert 3.0 < b / a < 5.0, errs


def test_precision_30_orbits_eq45_j2():
    # Issue item 2: default tolerances vs a tighter run, relative positions after 30
    # orbits of the Eq. (45) case with J2 agree to < 1 mm. Events off, so that the
    # step size is set by the tolerances alone (not by the event max_step).
    eq, pert = eq45_case(ORBIT)
    ctrl = PDController(4.01 * N_**2)
    kw = dict(orbits=30, controller=ctrl, j2=True, perturbation=pert, samples_per_orbit=4,
              collision_distance=None)
    a = simulate(eq, **kw)
    b = simulate(eq, rtol=1e-12, atol=1e-10, **kw)
    rel_a = a.hill[:, 0, :3] - a.hill[:, 1, :3]
    rel_b = b.hill[:, 0, :3] - b.hill[:, 1, :3]
    assert np.abs(rel_a - rel_b).max() < 1e-3
    assert np.abs(a.hill[:, :, :3] - b.hill[:, :, :3]).max() < 1e-3


def test_result_shapes_and_delta_v():
    eq, pert = eq45_case(ORBIT)
    r = simulate(eq, orbits=1, controller=PDController(8 * N_**2, 0.1 * N_), j2=True,
                 perturbation=pert, isp=200.0)
    nt = r.t.size
    assert r.hill.shape == (nt, 2, 6) and r.alpha.shape == (nt, 1)
    assert r.thrust.shape == (nt, 2, 3) and r.delta_v.shape == (2,)
    assert r.success and r.status is SimStatus.COMPLETED
    # delta-v is the time integral of |u| (trapezoid on 100 samples per orbit)
    trap = np.trapezoid(np.linalg.norm(r.thrust, axis=2), r.t, axis=0)
    np.testing.assert_allclose(r.delta_v, trap, rtol=1e-3)
    # rocket equation m (1 - exp(-dv / (g0 Isp)))
    np.testing.assert_allclose(r.propellant, eq.masses * (1 - np.exp(-r.delta_v / (9.80665 * 200))))
    np.testing.assert_allclose(r.alpha, eq.alpha[None, :].repeat(nt, 0))
    # ECI view consistent with the reference
    assert r.eci.shape == (nt, 2, 6)


def test_sample_and_hold_and_saturation():
    eq, pert = eq45_case(ORBIT)
    ctrl = PDController(8 * N_**2, 0.5 * N_)
    cont = simulate(eq, orbits=1, controller=ctrl, j2=False, perturbation=pert)
    dev_c = np.abs(cont.deviation[:, :, :2]).max()
    # zero-order hold converges to continuous control as the period shrinks (first order)
    errs = []
    for k in (100, 200):
        held = simulate(eq, orbits=1, controller=ctrl, j2=False, perturbation=pert,
                        control_period=ORBIT.period / k, samples_per_orbit=50)
        errs.append(np.abs(held.hill[:, :, :3] - cont.hill[::2, :, :3]).max())
    assert errs[0] < 0.5 * dev_c
    assert 1.6 < errs[0] / errs[1] < 2.4
    # held commands are constant between samples: with period = 2 output steps
    held2 = simulate(eq, orbits=1, controller=ctrl, j2=False, perturbation=pert,
                     control_period=ORBIT.period / 50)
    np.testing.assert_array_equal(held2.thrust[0:-1:2], held2.thrust[1::2])
    umax = 0.3 * np.linalg.norm(cont.thrust, axis=2).max()
    sat = simulate(eq, orbits=1, controller=ctrl, j2=False, perturbation=pert, max_thrust=umax)
    assert np.linalg.norm(sat.thrust, axis=2).max() <= umax * (1 + 1e-12)


def test_relative_along_track_variant_has_no_net_along_track_thrust():
    eq, pert = eq45_case(ORBIT)
    r = simulate(eq, orbits=1, controller=PDController(8 * N_**2, along_track="relative"),
                 j2=False, perturbation=pert)
    net = (r.thrust[:, :, 1] * eq.masses[None, :]).sum(axis=1)
    np.testing.assert_allclose(net, 0.0, atol=1e-15)


def test_reconfiguration_law_clipped_nonnegative():
    eq, _ = eq45_case(ORBIT)
    # a large downward kick on z1: Eq. (39) would ask for alpha < 0 at the start
    pert = np.zeros((2, 6))
    pert[0, 5] = 0.5
    r = simulate(eq, orbits=0.2, controller=ReconfigurationController(10.0, 0.5), j2=False,
                 perturbation=pert)
    assert r.alpha.min() == 0.0
    # The reference, Eq. (39) written out: alpha = -2 m1 n K_D z1' + m1 n^2 z1f, clipped
    # at 0, evaluated on the recorded z1' of the upper satellite (index 0, m1 = 1000 kg).
    # An upward kick of 0.05 m/s toward z1f = 20 m: the law asks for alpha < 0 while
    # z1' > n z1f / (2 K_D) = 0.023 m/s, then for alpha > 0; both branches are sampled.
    m1, n, kd, zf = 1000.0, ORBIT.n, 0.5, 20.0

    def law(hill):
        return -2 * m1 * n * kd * hill[:, 0, 5] + m1 * n**2 * zf

    assert law(r.hill).max() < 0                           # the first run: all clipped
    np.testing.assert_array_equal(r.alpha[:, 0], 0.0)
    pert[0, 5] = 0.05
    r = simulate(eq, orbits=0.3, controller=ReconfigurationController(zf, kd), j2=False,
                 perturbation=pert)
    assert r.success
    want = law(r.hill)
    assert (want < 0).sum() >= 5 and (want > 0).sum() >= 5
    np.testing.assert_allclose(r.alpha[:, 0], np.maximum(want, 0.0), rtol=1e-12,
                               atol=1e-15 * m1 * n**2 * zf)


# --------------------------------------------------------------- bad input
def test_bad_input_negative_alpha():
    eq, _ = eq45_case(ORBIT)
    with pytest.raises(InputError, match=">= 0"):
        simulate(eq, orbits=1, controller=ConstantAlpha([-0.01]))
    with pytest.raises(InputError, match="expected"):
        simulate(eq, orbits=1, controller=ConstantAlpha([0.01, 0.02]))


def test_bad_input_nonfinite_state():
    eq, pert = eq45_case(ORBIT)
    pert[1, 3] = np.inf
    with pytest.raises(InputError, match="finite"):
        simulate(eq, orbits=1, perturbation=pert)
    with pytest.raises(InputError, match=r"expected \(2, 6\)"):
        simulate(eq, orbits=1, perturbation=np.zeros((3, 6)))


def test_bad_input_orbit_below_surface():
    with pytest.raises(InputError, match="above Earth's surface"):
        chain_equilibrium([1000.0, 100.0], [110.0], Orbit(radius=6.0e6))


def test_bad_input_control_period_longer_than_run():
    eq, _ = eq45_case(ORBIT)
    with pytest.raises(InputError, match="longer than the run"):
        simulate(eq, orbits=1, control_period=2 * ORBIT.period)
    with pytest.raises(InputError, match="exactly one"):
        simulate(eq)
    with pytest.raises(InputError, match="must be one of"):
        simulate(eq, orbits=1, reference_start="kepler")


class _NaNController(Controller):
    """NaN (or inf) in one field of the command after t = 100 s."""

    def __init__(self, field="thrust", value=np.nan):
        self.field, self.value = field, value

    def command(self, t, hill):
        u = np.zeros((hill.shape[0], 3))
        a = np.array(self.context.equilibrium.alpha)
        bad = t > 100.0
        if bad and self.field == "thrust":
            u[:] = self.value
        if bad and self.field == "alpha":
            a[:] = self.value
        return Command(thrust=u, alpha=a)


class _JumpThrustController(Controller):
    """A finite thrust step of 1e20 m/s^2 on satellite 0 at t = 100 s: no step across the
    jump meets the tolerances (its error is ~1e20 h^2 m, above atol = 1e-8 m for any step
    h longer than the solver's minimum, 10 float spacings at t = 100 s, ~1.4e-13 s), so
    the integrator stops with "step size too small"."""

    def command(self, t, hill):
        u = np.zeros((hill.shape[0], 3))
        if t > 100.0:
            u[0, 0] = 1e20
        return Command(thrust=u)


def test_integration_failure_reports_solver_message():
    # (until the sim-kernel branch this used a NaN thrust, now refused as bad input:
    # test_nonfinite_command_is_refused)
    eq, _ = eq45_case(ORBIT)
    r = simulate(eq, orbits=0.5, controller=_JumpThrustController(), j2=False)
    assert not r.success and r.status is SimStatus.FAILED
    assert "integration failed" in r.message and len(r.message) > 25
    assert r.t[-1] < 0.5 * ORBIT.period
    with pytest.raises(SolveFailed, match="integration failed"):
        simulate(eq, orbits=0.5, controller=_JumpThrustController(), j2=False, check=True)


@pytest.mark.parametrize("field", ["thrust", "alpha"])
@pytest.mark.parametrize("value", [np.nan, np.inf])
@pytest.mark.parametrize("control_period", [None, 60.0])
def test_nonfinite_command_is_refused(field, value, control_period):
    # Issue 8: a non-finite command is bad input, refused before it is integrated; the
    # message names the controller class, the time (> 100 s, when the controller
    # turns bad) and the field.
    eq, _ = eq45_case(ORBIT)
    with pytest.raises(InputError, match=rf"_NaNController returned a non-finite {field} "
                                         rf"at t = 1\d\d(\.\d+)? s") as err:
        simulate(eq, orbits=0.5, controller=_NaNController(field, value), j2=False,
                 control_period=control_period)
    assert err.value.field == field
    # inside a list the combination names its members
    with pytest.raises(InputError, match=r"CombinedController\[PDController, _NaNController\]"):
        simulate(eq, orbits=0.5, controller=[PDController(N_**2), _NaNController(field, value)],
                 j2=False, control_period=control_period)


def test_collision_event_stops_run():
    pos = np.array([[0.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    eq = Equilibrium([100.0, 100.0], pos, np.zeros((0, 2), int), np.zeros(0), ORBIT)
    pert = np.zeros((2, 6))
    pert[0, 4] = 0.05   # closing at 5 cm/s
    r = simulate(eq, orbits=0.5, j2=False, perturbation=pert, collision_distance=0.5,
                 max_step=5.0)
    assert r.status is SimStatus.COLLISION and not r.success
    assert r.t_events["collision"].size == 1
    gap = np.linalg.norm(r.hill[-1, 0, :3] - r.hill[-1, 1, :3])
    assert abs(gap - 0.5) < 1e-6


def test_beam_crossing_event_stops_run():
    base, _ = eq45_case(ORBIT)
    pos = np.vstack([base.positions, [0.0, 10.5, 0.0]])
    eq = Equilibrium([1000.0, 100.0, 50.0], pos, base.links, base.alpha, ORBIT)
    pert = np.zeros((3, 6))
    pert[2, 4] = -0.005   # drifts toward the beam at y = 10
    r = simulate(eq, orbits=0.2, j2=False, perturbation=pert, beam_clearance=0.1,
                 controller=PDController(8 * N_**2))
    assert r.status is SimStatus.BEAM_CROSSING
    assert r.t_events["beam_crossing"].size == 1
