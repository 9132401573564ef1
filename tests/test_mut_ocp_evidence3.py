"""The evidence checker, third part (mutation testing of issue 13,
momex_opt.ocp.evidence; a new file so that earlier verdicts are kept).

Reference: one "satellite" whose axes are harmonic oscillators, in closed form.
"""

import numpy as np
import pytest

from momex_opt.ocp import evidence


def _oscillator(t, y, w2, thrust):
    return np.concatenate([y[3:], -w2 * y[:3] + thrust])


@pytest.mark.parametrize("samples", [1, 2])
def test_integrate_interval_with_one_or_two_samples_gives_both_ends(samples):
    w2, dt = 4e-6, 2500.0
    y0 = np.array([1.0, -0.5, 0.7, 1e-3, 3e-3, -2e-3])
    end, pts = evidence.integrate_interval(_oscillator, y0, dt, w2, np.zeros(3), samples)
    assert pts.shape == (samples + 1, 1, 6)
    w = np.sqrt(w2)
    for s, t in enumerate(np.linspace(0.0, dt, samples + 1)):
        x = y0[:3] * np.cos(w * t) + y0[3:] / w * np.sin(w * t)
        v = -y0[:3] * w * np.sin(w * t) + y0[3:] * np.cos(w * t)
        np.testing.assert_allclose(pts[s, 0], np.concatenate([x, v]), rtol=0, atol=1e-10)
    np.testing.assert_allclose(end, pts[-1, 0], rtol=0, atol=1e-10)


def test_a_velocity_defect_is_not_a_position_defect():
    # a lone satellite at rest at the origin of Hill's frame stays there (no links,
    # no thrust) but for its z oscillation; the last node carries 0.5 m/s along x and
    # no position error
    import momex_opt as mx
    from momex_opt.ocp import ReconfigurationProblem
    orb = mx.Orbit(6800e3)
    lone = mx.chain_equilibrium_from_positions([100.0], [0.0], orb)
    dev = np.zeros((1, 6))
    dev[0, 2] = 1e-3                                    # sets the length scale, 1 mm
    p = ReconfigurationProblem(lone, lone, 600.0, intervals=3, initial_deviation=dev)
    hill = np.zeros((4, 1, 6))
    hill[0, 0, 2] = 1e-3
    hill[1:, 0, 2] = 1e-3 * np.cos(orb.n * p.dt * np.arange(1, 4))   # z'' = -n^2 z
    hill[1:, 0, 5] = -1e-3 * orb.n * np.sin(orb.n * p.dt * np.arange(1, 4))
    hill[3, 0, 3] = 0.5
    v = evidence.evaluate(p, hill, np.zeros((3, 0)), np.zeros((3, 1, 3)))["violations"]
    assert v["dynamics_velocity_m_s"] == pytest.approx(0.5, rel=1e-9)
    assert v["terminal_velocity_m_s"] == pytest.approx(0.5, rel=1e-12)
    assert v["dynamics_position_m"] < 1e-12
