"""Issue item 6 machinery and the reference-start effect under J2 (item 1)."""

import numpy as np
import pytest

from momex_opt import critical_gain
from momex_opt.section5 import eq45_case, eq47_case, nonlinear_critical_gain, run_case


def test_gain_search_recovers_linear_bound_without_j2():
    # Without J2 the nonlinear critical gain must bracket the linear one,
    # critical_gain(eq) = 4 n^2 (Eq. 32), to the search resolution (0.2 / 2^3 n^2).
    eq, pert = eq45_case()
    res = nonlinear_critical_gain(eq, pert, 3.9, 4.1, j2=False, orbits=20, iterations=3)
    lo, hi = res.bracket
    assert res.found and lo <= critical_gain(eq) / eq.n**2 <= hi


@pytest.mark.slow
def test_gain_search_five_craft_without_j2():
    # Eq. (38): 13 n^2 for five equal masses
    eq, pert = eq47_case()
    res = nonlinear_critical_gain(eq, pert, 12.8, 13.2, j2=False, orbits=20, iterations=4)
    lo, hi = res.bracket
    assert res.found and lo <= critical_gain(eq) / eq.n**2 <= hi


def test_reference_start_changes_out_of_plane_response():
    # Issue item 1: an osculating-circular reference is eccentric under J2 and drives
    # the undamped z oscillators at resonance; the first-order J2 start ("j2_mean")
    # does not. Fig. 7 settings, 10 orbits: the z excursions differ by > 10x.
    circ = run_case("fig7", orbits=10, reference_start="circular", samples_per_orbit=50)
    mean = run_case("fig7", orbits=10, reference_start="j2_mean", samples_per_orbit=50)
    dz_c = np.abs(circ.deviation[:, 0, 2]).max()
    dz_m = np.abs(mean.deviation[:, 0, 2]).max()
    assert dz_c > 10 * dz_m
