"""Reconfiguration by modulating the exchange force (Sec. IV): the Eq. (39) law and the
analytic responses Eq. (41)/(43) against numerical integration of the linear z model."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import momex_opt as mx
from momex_opt.exceptions import InputError

from conftest import mean_motion

# Sec. V reconfiguration: m1 = 1000 kg, m2 = 100 kg, r = 6800 km, z1 from 10 m to 20 m
# (z2 from -100 m to -200 m by Eq. 9).
M1, M2, Z1O, Z1F = 1000.0, 100.0, 10.0, 20.0
N_LEO = mean_motion(6800e3)


def test_eq39_law_values():
    # Eq. (39): alpha = -2 m1 n K_D z1' + m1 n^2 z1f, typed from the paper.
    n, kd, rate = N_LEO, 0.5, np.array([0.0, 1e-3, -2e-3])
    ref = -2 * M1 * n * kd * rate + M1 * n**2 * Z1F
    np.testing.assert_allclose(mx.reconfiguration_alpha(rate, M1, n, kd, Z1F), ref, rtol=1e-14)
    # at rest on the new nominal: Eq. (10) alpha = m1 n^2 z1f
    assert mx.reconfiguration_alpha(0.0, M1, n, kd, Z1F) == pytest.approx(M1 * n**2 * Z1F, rel=1e-15)


def _integrate(damping, t_eval):
    """z1'' = -n^2 z1 + alpha/m1, z2'' = -n^2 z2 - alpha/m2 (Eq. 1, z rows, small x, y),
    alpha from Eq. (39); both start at rest in the initial equilibrium (Eq. 9)."""
    n = N_LEO

    def rhs(t, x):
        z1, z2, v1, v2 = x
        alpha = mx.reconfiguration_alpha(v1, M1, n, damping, Z1F)
        return [v1, v2, -n**2 * z1 + alpha / M1, -n**2 * z2 - alpha / M2]

    x0 = [Z1O, -M1 / M2 * Z1O, 0.0, 0.0]
    sol = solve_ivp(rhs, (0.0, t_eval[-1]), x0, t_eval=t_eval, method="DOP853",
                    rtol=1e-12, atol=1e-12)
    assert sol.success
    return sol.y


@pytest.mark.parametrize("damping", [0.5, 1.0, 1.5])
def test_response_matches_integration(damping):
    # Eq. (41) and (43) (and their critically / over-damped forms) vs DOP853 at
    # rtol = atol = 1e-12 over three orbits. The global integration error grows to
    # ~2e-11 of the signal (measured: 4e-9 m on |z2| ~ 200 m), so we allow 1e-10 of
    # each signal's size: tight, with a 5x margin.
    t = np.linspace(0.0, 3 * 2 * np.pi / N_LEO, 400)
    z1, z2 = mx.reconfiguration_response(t, Z1O, Z1F, M1, M2, N_LEO, damping)
    ref = _integrate(damping, t)
    np.testing.assert_allclose(z1, ref[0], rtol=0, atol=1e-10 * np.abs(ref[0]).max())
    np.testing.assert_allclose(z2, ref[1], rtol=0, atol=1e-10 * np.abs(ref[1]).max())
    # initial equilibrium and final nominal z2f = -(m1/m2) z1f (Eq. 9, 43)
    assert z1[0] == pytest.approx(Z1O, abs=1e-12) and z2[0] == pytest.approx(-100.0, abs=1e-10)


def test_eq41_closed_form_underdamped():
    # Eq. (41) typed from the paper, K_D = 0.5 (Sec. V), omega_d = n sqrt(1 - K_D^2).
    n, kd = N_LEO, 0.5
    t = np.linspace(0.0, 5e4, 257)
    wd = n * np.sqrt(1 - kd**2)
    dz = Z1F - Z1O
    z1_ref = np.exp(-kd * n * t) * (-dz * np.cos(wd * t) - dz * kd * n / wd * np.sin(wd * t)) + Z1F
    z2_ref = (M1 / M2) * n * kd * np.exp(-kd * n * t) * (
        dz / (kd * n) * np.cos(wd * t) + dz / wd * np.sin(wd * t)) - M1 / M2 * Z1F    # Eq. (43)
    z1, z2 = mx.reconfiguration_response(t, Z1O, Z1F, M1, M2, n, kd)
    np.testing.assert_allclose(z1, z1_ref, rtol=1e-13)
    np.testing.assert_allclose(z2, z2_ref, rtol=1e-13)
    # Eq. (43) is -(m1/m2) Eq. (41): centre of mass stays on the reference
    np.testing.assert_allclose(M1 * z1 + M2 * z2, 0.0, atol=1e-10)
    # overshoot of a 2nd-order system with damping 0.5: exp(-pi z/sqrt(1-z^2)) = 16.3 %
    # ("moderate overshoot", Sec. V), at t = pi / omega_d.
    tp = np.pi / wd
    z1p, _ = mx.reconfiguration_response([tp], Z1O, Z1F, M1, M2, n, kd)
    assert (z1p[0] - Z1F) / (Z1F - Z1O) == pytest.approx(np.exp(-np.pi * kd / np.sqrt(1 - kd**2)),
                                                         rel=1e-12)


def test_response_continuous_across_critical_damping():
    # The K_D = 1 branch is the limit of both neighbours: |z(1 +- 1e-6) - z(1)| = O(1e-6 dz).
    t = np.linspace(0.0, 4e4, 101)
    z_c, _ = mx.reconfiguration_response(t, Z1O, Z1F, M1, M2, N_LEO, 1.0)
    for kd in (1 - 1e-6, 1 + 1e-6):
        z, _ = mx.reconfiguration_response(t, Z1O, Z1F, M1, M2, N_LEO, kd)
        np.testing.assert_allclose(z, z_c, rtol=0, atol=1e-5)


def test_reconfiguration_bad_input():
    with pytest.raises(InputError, match=r"t\[1\] = -5\.0 s: times must be >= 0") as err:
        mx.reconfiguration_response([0.0, -5.0, 10.0], Z1O, Z1F, M1, M2, N_LEO, 0.5)
    assert err.value.field == "t"
    with pytest.raises(InputError, match=r"damping = 0\.0: must be > 0"):
        mx.reconfiguration_response([0.0], Z1O, Z1F, M1, M2, N_LEO, 0.0)
    with pytest.raises(InputError, match=r"m2 = -100\.0: must be > 0"):
        mx.reconfiguration_response([0.0], Z1O, Z1F, M1, -100.0, N_LEO, 0.5)
    with pytest.raises(InputError, match=r"t\[0\] = nan: must be finite"):
        mx.reconfiguration_response([np.nan], Z1O, Z1F, M1, M2, N_LEO, 0.5)
    with pytest.raises(InputError, match=r"z1_final = -1\.0: must be > 0"):
        mx.reconfiguration_alpha(0.0, M1, N_LEO, 0.5, -1.0)
