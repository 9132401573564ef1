"""Further mutation survivors of momex_opt.mpc (issue 13): the comparison's default
settings as the module docstring states them (dt = 60 s, H = 20, 3e-5 m/s^2, 1 m
deadband, 10 orbits with J2), read from the calls it makes, and the peak in-plane
deviation that must not include z.
"""

import math

import numpy as np
import pytest

import momex_opt.mpc.comparison as cmp
from momex_opt.section5 import eq45_case
from momex_opt.sim import DEFAULT_INCLINATION


class Flown(Exception):
    pass


def test_defaults_are_the_documented_settings(monkeypatch):
    made, flown = [], []

    class Recorder:
        def __init__(self, eq, dt, **kw):
            made.append((dt, kw))

    def fly(eq, **kw):
        flown.append(kw)
        raise Flown

    monkeypatch.setattr(cmp, "MPCController", Recorder)
    monkeypatch.setattr(cmp, "simulate", fly)
    eq, p = eq45_case()
    with pytest.raises(Flown):
        cmp.compare_mpc_pd({"eq45": (eq, p, (4.01,))})
    assert made == [(60.0, dict(horizon=20, thrust_max=3e-5, thrust_norm="euclidean")),
                    (60.0, dict(horizon=20, thrust_max=3e-5, thrust_norm="euclidean",
                                cost="l1")),
                    (60.0, dict(horizon=20, thrust_max=3e-5, thrust_norm="euclidean",
                                deadband=1.0))]
    (kw,) = flown                                   # the PD law is flown first
    ctrl = kw.pop("controller")
    assert ctrl.kp_in == pytest.approx(4.01 * eq.n**2, rel=1e-15)
    assert kw.pop("perturbation") is p
    assert kw == dict(orbits=10.0, j2=True, inclination=DEFAULT_INCLINATION, max_thrust=3e-5)


def test_peak_in_plane_leaves_z_out():
    eq, p = eq45_case()
    p = p.copy()
    p[1, 2] = 0.05                       # 5 cm out of plane, 1 cm in plane
    c = cmp.compare_mpc_pd({"eq45": (eq, p, (4.01,))}, orbits=0.01, dt=30.0, horizon=2,
                           j2=False)
    for r in c.rows:
        res = c.results["eq45", r["law"]]
        dev = res.deviation
        assert r["peak_inplane_m"] == np.abs(dev[:, :, :2]).max() < 0.02
        assert r["peak_z_m"] == np.abs(dev[:, :, 2]).max() > 0.04


def test_z_link_threshold_is_relative_to_the_largest_input_column(monkeypatch):
    """Two satellites along-track with z = +-dz (alpha = 0 balances within round-off):
    a link force moves z by ~ dz / 10 m of its unit; max|B_z| / max|B| = 2e-12 at
    dz = 1e-11 m (kept: above 1e-12) and 2e-13 at dz = 1e-12 m (refused)."""
    import control

    import momex_opt as mx
    from momex_opt.mpc import MPCController

    def dlqr(*a, **k):
        raise ValueError("reached")

    monkeypatch.setattr(control, "dlqr", dlqr)
    orbit = mx.Orbit(radius=6800e3)
    for dz, kept in ((1e-11, True), (1e-12, False)):
        eq = mx.Equilibrium(masses=[100.0, 100.0], positions=[[0, 0, dz], [0, 10.0, -dz]],
                            links=[[0, 1]], alpha=[0.0], orbit=orbit)
        if kept:
            with pytest.raises(mx.InputError) as e:   # past the z check, at the Riccati step
                MPCController(eq, 60.0, horizon=2, alpha_control=True)
            assert e.value.field == "Q" and "(reached)" in str(e.value)
        else:
            with pytest.raises(mx.InputError, match="no link can move z"):
                MPCController(eq, 60.0, horizon=2, alpha_control=True)
