"""ReconfigurationProblem's rules, each refusal by its field and whole message, both sides
of each bound (mutation survivors of issue 13, momex_opt.ocp.problem).

References: the rules of the class docstring typed here (1 <= intervals <= 20000, at most
50 orbits, each interval at least 1e-9 / n, alpha_max >= target.alpha, distances at the
start and the target), n from Kepler's law (conftest), the Eq. (10) forces
alpha = m1 n^2 z1 of the chains below, and point-to-segment distances worked out by hand.
"""

import math

import numpy as np
import pytest

import momex_opt as mx
from momex_opt.exceptions import DimensionError, InputError
from momex_opt.ocp import ReconfigurationProblem as RP
from momex_opt.ocp.problem import beam_distances

from conftest import mean_motion

ORB = mx.Orbit(6800e3)
N_K = mean_motion(6800e3)
PERIOD = 2 * math.pi / N_K
# the Eq. (45) pair (centre of mass at 0: 1000 * 10 = 100 * 100), spacing 110 m exactly
PAIR = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], ORB)
PAIR2 = mx.chain_equilibrium_from_positions([1000.0, 100.0], [20.0, -200.0], ORB)
# three in a chain (1000 * 10 = 100 * 50 + 10 * 500): spacings 60 and 450 m; satellite 0
# is 60 m from the beam of link (1, 2), satellite 2 is 450 m from the beam of link (0, 1)
THREE = mx.chain_equilibrium_from_positions([1000.0, 100.0, 10.0], [10.0, -50.0, -500.0], ORB)
# the same chain halved: 30 m and 225 m
THREE_HALF = mx.chain_equilibrium_from_positions([1000.0, 100.0, 10.0], [5.0, -25.0, -250.0],
                                                 ORB)
LONE = mx.chain_equilibrium([100.0], [], ORB)


def _refused(exc, field, message, *args, **kw):
    with pytest.raises(exc) as e:
        RP(*args, **kw)
    assert e.value.field == field
    assert str(e.value) == message
    return e.value


# ------------------------------------------------------------ the two equilibria
@pytest.mark.parametrize("which", ["start", "target"])
def test_an_equilibrium_is_required_for_start_and_target(which):
    args = {"start": PAIR, "target": PAIR2, which: [1.0, 2.0]}
    _refused(InputError, which, f"{which} is a list: must be an Equilibrium "
             f"(momex_opt.chain_equilibrium, solve_equilibrium, ...)",
             args["start"], args["target"], PERIOD)


def test_other_masses_message():
    other = mx.chain_equilibrium_from_positions([500.0, 50.0], [10.0, -100.0], ORB)
    _refused(InputError, "target.masses", "target.masses = [500.0, 50.0] differ from "
             "start.masses = [1000.0, 100.0]: a reconfiguration keeps the satellites",
             PAIR, other, PERIOD)


def test_other_links_of_the_same_shape_are_refused():
    flipped = mx.Equilibrium(masses=PAIR.masses, positions=PAIR.positions, links=[[1, 0]],
                             alpha=PAIR.alpha, orbit=ORB)
    _refused(InputError, "target.links", "target.links = [[1, 0]] differ from start.links = "
             "[[0, 1]]: a reconfiguration keeps the links", PAIR, flipped, PERIOD)


def test_other_orbit_is_refused():
    high = mx.Orbit(7000e3)
    other = mx.chain_equilibrium_from_positions([1000.0, 100.0], [10.0, -100.0], high)
    _refused(InputError, "target.orbit", f"target.orbit = {high} differs from start.orbit = "
             f"{ORB}", PAIR, other, PERIOD)


# ------------------------------------------------------------ duration and intervals
def test_duration_must_be_positive_message():
    _refused(InputError, "duration", "duration = 0.0: must be > 0", PAIR, PAIR2, 0.0)


@pytest.mark.parametrize("bad", [2.5, True, np.True_, "40"])
def test_intervals_type_message(bad):
    _refused(InputError, "intervals", f"intervals = {bad!r}: must be an integer",
             PAIR, PAIR2, PERIOD, intervals=bad)


@pytest.mark.parametrize("k, accepted", [(0, False), (1, True), (20_000, True),
                                         (20_001, False)])
def test_intervals_between_1_and_20000(k, accepted):
    if accepted:
        p = RP(PAIR, PAIR2, PERIOD, intervals=k)
        assert p.intervals == k and p.dt == PERIOD / k
    else:
        _refused(InputError, "intervals", f"intervals = {k}: must be between 1 and 20000",
                 PAIR, PAIR2, PERIOD, intervals=k)


def test_numpy_integer_intervals_are_kept_as_int():
    p = RP(PAIR, PAIR2, PERIOD, intervals=np.int64(7))
    assert p.intervals == 7 and type(p.intervals) is int


@pytest.mark.parametrize("k", [1, 3])
@pytest.mark.parametrize("factor, accepted", [(0.999, False), (1.001, True)])
def test_each_interval_at_least_1e_9_over_n(k, factor, accepted):
    duration = factor * 1e-9 * k / N_K
    if accepted:
        assert RP(PAIR, PAIR2, duration, intervals=k).duration == duration
    else:
        _refused(InputError, "duration", f"duration = {duration:g} s: too short for {k} "
                 f"intervals (each must be at least 1e-9 / n = {1e-9 / N_K:.3g} s)",
                 PAIR, PAIR2, duration, intervals=k)


def test_at_most_50_orbits():
    assert ORB.period == pytest.approx(PERIOD, rel=1e-12)
    RP(PAIR, PAIR2, 50 * ORB.period)                         # exactly 50 orbits: accepted
    d = 50 * ORB.period * (1 + 1e-12)
    _refused(InputError, "duration", f"duration = {d:g} s is more than 50 orbits: the in-plane "
             f"motion is unstable and a longer manoeuvre is not a reconfiguration",
             PAIR, PAIR2, d)


# ------------------------------------------------------------ the choices
@pytest.mark.parametrize("name, value, allowed", [
    ("thrust_norm", "l1", "('axis', 'l2')"),
    ("objective", "fuel", "('propellant', 'delta_v')"),
    ("dynamics", "j2", "('hill', 'nonlinear', 'frozen')")])
def test_choice_messages(name, value, allowed):
    _refused(InputError, name, f"{name} = {value!r}: must be one of {allowed}",
             PAIR, PAIR2, PERIOD, **{name: value})


@pytest.mark.parametrize("name", ["thrust_norm", "objective", "dynamics"])
def test_every_documented_choice_is_accepted(name):
    for value in {"thrust_norm": ("axis", "l2"), "objective": ("propellant", "delta_v"),
                  "dynamics": ("hill", "nonlinear", "frozen")}[name]:
        assert getattr(RP(PAIR, PAIR2, PERIOD, **{name: value}), name) == value


# ------------------------------------------------------------ force limits
@pytest.mark.parametrize("name", ["alpha_max", "alpha_rate_max"])
def test_force_limit_scalar_is_one_per_link_read_only(name):
    p = RP(THREE, THREE, PERIOD, **{name: 2})
    v = getattr(p, name)
    assert v.dtype == float and v.tolist() == [2.0, 2.0]
    assert not v.flags.writeable
    p = RP(THREE, THREE, PERIOD, **{name: [3.0, 4.0]})
    assert getattr(p, name).tolist() == [3.0, 4.0]
    assert not getattr(p, name).flags.writeable
    assert getattr(RP(THREE, THREE, PERIOD), name) is None


@pytest.mark.parametrize("name", ["alpha_max", "alpha_rate_max"])
def test_force_limit_shape_and_sign_messages(name):
    _refused(DimensionError, name, f"{name} has shape (3,): expected a scalar or shape (2,), "
             f"one per link", THREE, THREE, PERIOD, **{name: [1.0, 2.0, 3.0]})
    _refused(InputError, name, f"{name}[1] = 0.0: must be > 0", THREE, THREE, PERIOD,
             **{name: [1.0, 0.0]})
    _refused(InputError, name, f"{name} = -1.0: must be > 0", THREE, THREE, PERIOD,
             **{name: -1.0})


@pytest.mark.parametrize("factor, accepted", [(1 - 1e-13, True), (1 - 1e-11, False)])
def test_alpha_max_at_the_target_force_both_sides(factor, accepted):
    need = 1000.0 * N_K**2 * 10.0 * np.array([1.0, 0.5])   # Eq. (10) down the chain
    np.testing.assert_allclose(THREE.alpha, need, rtol=1e-9)
    amax = [1.0, THREE.alpha[1] * factor]                   # the second link is the short one
    if accepted:
        RP(THREE, THREE, PERIOD, alpha_max=amax)
    else:
        _refused(InputError, "alpha_max", f"alpha_max[1] = {amax[1]:.6g} N is below the "
                 f"{THREE.alpha[1]:.6g} N that link (1, 2) needs to hold the target "
                 f"(target.alpha): the formation could not stay there",
                 THREE, THREE, PERIOD, alpha_max=amax)


# ------------------------------------------------------------ positive scalars, stored
@pytest.mark.parametrize("name", ["thrust_max", "isp", "min_distance", "beam_clearance"])
def test_positive_scalar_messages(name):
    _refused(InputError, name, f"{name} = 0.0: must be > 0", PAIR, PAIR2, PERIOD,
             **{name: 0.0})


def test_fields_are_stored_converted():
    dev = [[0.0, 0.0, 0.5, 0.0, 0.0, 0.0], [0.0] * 6]
    p = RP(PAIR, PAIR2, 5000, intervals=np.int32(10), initial_deviation=dev, thrust_max=1,
           isp=300, min_distance=2, beam_clearance=3)
    for name, value in (("duration", 5000.0), ("thrust_max", 1.0), ("isp", 300.0),
                        ("min_distance", 2.0), ("beam_clearance", 3.0)):
        assert getattr(p, name) == value and type(getattr(p, name)) is float, name
    assert type(p.intervals) is int and p.intervals == 10
    assert isinstance(p.initial_deviation, np.ndarray)
    np.testing.assert_array_equal(p.initial_deviation, dev)
    assert not p.initial_deviation.flags.writeable
    assert p.dt == 500.0


def test_default_deviation_is_zero_and_read_only():
    p = RP(PAIR, PAIR2, PERIOD)
    np.testing.assert_array_equal(p.initial_deviation, np.zeros((2, 6)))
    assert not p.initial_deviation.flags.writeable
    assert (p.intervals, p.thrust_norm, p.objective, p.dynamics) == (200, "axis",
                                                                     "propellant", "hill")
    assert (p.alpha_max, p.thrust_max, p.isp, p.min_distance, p.beam_clearance,
            p.alpha_rate_max) == (None,) * 6


def test_initial_deviation_shape_message():
    _refused(DimensionError, "initial_deviation", "initial_deviation has shape (2, 3): "
             "expected (2, 6)", PAIR, PAIR2, PERIOD, initial_deviation=np.zeros((2, 3)))


def test_initial_deviation_beyond_the_hill_extent_is_named():
    dev = np.zeros((2, 6))
    dev[1, 1] = 1e7                                  # 10 000 km along-track
    with pytest.raises(InputError) as e:
        RP(PAIR, PAIR2, PERIOD, initial_deviation=dev)
    assert e.value.field == "initial_deviation"
    assert str(e.value).startswith("initial_deviation[1] is 1e+07 m from the reference")


# ------------------------------------------------------------ distances
@pytest.mark.parametrize("factor, accepted", [(0.5, False), (2.0, True)])
def test_on_top_of_each_other_is_relative_to_the_length_scale(factor, accepted):
    # the pair's length scale is its largest |coordinate|, 100 m: tolerance 1e-4 m
    assert PAIR.length_scale == 100.0
    dev = np.zeros((2, 6))
    gap = factor * 1e-6 * 100.0
    dev[0, 2] = -110.0 + gap
    if accepted:
        RP(PAIR, PAIR2, PERIOD, initial_deviation=dev)
    else:
        d = np.linalg.norm(PAIR.positions[0] + dev[0, :3] - PAIR.positions[1])
        _refused(InputError, "initial_deviation", f"initial_deviation puts satellites 0 and 1 "
                 f"{d:.3g} m apart: they start on top of each other",
                 PAIR, PAIR2, PERIOD, initial_deviation=dev)


def test_on_top_names_the_closest_pair():
    dev = np.zeros((3, 6))
    dev[2, 2] = 450.0 - 1e-5                          # satellite 2 onto satellite 1
    with pytest.raises(InputError, match="puts satellites 1 and 2 ") as e:
        RP(THREE, THREE, PERIOD, initial_deviation=dev)
    assert e.value.field == "initial_deviation"


def test_a_lone_satellite_has_no_distances_to_keep():
    p = RP(LONE, LONE, PERIOD, min_distance=1.0, beam_clearance=1.0)
    assert (p.nsats, p.nlinks, p.min_distance, p.beam_clearance) == (1, 0, 1.0, 1.0)


def test_min_distance_equal_to_the_spacing_is_accepted():
    RP(PAIR, PAIR2, PERIOD, min_distance=110.0)
    d = np.nextafter(110.0, np.inf)
    _refused(InputError, "min_distance", f"min_distance = {d:g} m is larger than the 110 m "
             f"between satellites 0 and 1 at the start: the constraint fails before the "
             f"manoeuvre starts or after it ends", PAIR, PAIR2, PERIOD, min_distance=d)


def test_min_distance_at_the_target_names_the_closest_pair():
    # start spacings 60 and 450 m, target 30 and 225 m
    RP(THREE, THREE_HALF, PERIOD, min_distance=30.0)
    _refused(InputError, "min_distance", "min_distance = 45 m is larger than the 30 m between "
             "satellites 0 and 1 at the target: the constraint fails before the manoeuvre "
             "starts or after it ends", THREE, THREE_HALF, PERIOD, min_distance=45.0)
    far = np.zeros((3, 6))
    far[0, 2] = 1000.0                                # now 1 and 2 are the closest (450 m)
    _refused(InputError, "min_distance", "min_distance = 500 m is larger than the 450 m "
             "between satellites 1 and 2 at the start: the constraint fails before the "
             "manoeuvre starts or after it ends", THREE, THREE, PERIOD,
             initial_deviation=far, min_distance=500.0)


def test_beam_clearance_both_sides_and_at_the_target():
    # a pair has no satellite outside its only link: any clearance holds
    assert RP(PAIR, PAIR2, PERIOD, beam_clearance=1e3).beam_clearance == 1e3
    RP(THREE, THREE, PERIOD, beam_clearance=60.0)     # satellite 0, 60 m from beam (1, 2)
    c = np.nextafter(60.0, np.inf)
    _refused(InputError, "beam_clearance", f"beam_clearance = {c:g} m is larger than the 60 m "
             f"between satellite 0 and the beam of link (1, 2) at the start",
             THREE, THREE, PERIOD, beam_clearance=c)
    _refused(InputError, "beam_clearance", "beam_clearance = 45 m is larger than the 30 m "
             "between satellite 0 and the beam of link (1, 2) at the target",
             THREE, THREE_HALF, PERIOD, beam_clearance=45.0)


def test_beam_distances_by_hand():
    pos = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 10.0], [3.0, 4.0, 5.0],
                    [0.0, 0.0, -2.0], [0.0, 3.0, 14.0]])
    links = np.array([[0, 1], [2, 3]])
    d, k, l = beam_distances(pos, links)
    # pairs (satellite, link) not in the link, satellite-major
    assert k.tolist() == [0, 1, 2, 3, 4, 4] and l.tolist() == [1, 1, 0, 0, 0, 1]
    seg = pos[3] - pos[2]                            # (-3, -4, -7), |.|^2 = 74
    def to_23(p):
        s = min(max(np.dot(p - pos[2], seg) / 74.0, 0.0), 1.0)
        return np.linalg.norm(p - pos[2] - s * seg)
    expected = [to_23(pos[0]), to_23(pos[1]),
                5.0,       # (3, 4, 5): foot inside the segment, distance sqrt(9 + 16)
                2.0,       # below the lower end
                5.0,       # above the upper end: |(0, 3, 4)|
                to_23(pos[4])]
    np.testing.assert_allclose(d, expected, rtol=1e-14)
    assert d[0] == pytest.approx(np.linalg.norm(np.cross(pos[0] - pos[2], seg)) / np.sqrt(74))


# ------------------------------------------------------------ derived quantities
def test_states_weights_units_and_summary():
    dev = np.zeros((3, 6))
    dev[1] = [0.1, 0.2, 0.3, 1e-3, 2e-3, 3e-3]
    p = RP(THREE, THREE_HALF, 3000.0, intervals=30, initial_deviation=dev, alpha_max=1.0,
           thrust_max=1e-3, min_distance=5.0, beam_clearance=4.0, alpha_rate_max=2.0)
    assert (p.nsats, p.nlinks, p.dt) == (3, 2, 100.0)
    assert p.n == pytest.approx(N_K, rel=1e-12)
    x0 = np.zeros((3, 6))
    x0[:, 2] = [10.0, -50.0, -500.0]
    np.testing.assert_array_equal(p.initial_state(), x0 + dev)
    xf = np.zeros((3, 6))
    xf[:, 2] = [5.0, -25.0, -250.0]
    np.testing.assert_array_equal(p.final_state(), xf)
    np.testing.assert_array_equal(p.propellant_weights(), [1000.0, 100.0, 10.0])
    assert p.objective_unit() == "kg m/s"
    s = p.summary()
    assert s == {
        "nsats": 3, "nlinks": 2, "duration_s": 3000.0, "intervals": 30, "dynamics": "hill",
        "objective": "propellant", "objective_unit": "kg m/s", "thrust_norm": "axis",
        "thrust_max_m_s2": 1e-3, "alpha_max_N": [1.0, 1.0], "alpha_rate_max_N_s": [2.0, 2.0],
        "isp_s": None, "min_distance_m": 5.0, "beam_clearance_m": 4.0,
        "start_positions_m": x0[:, :3].tolist(), "target_positions_m": xf[:, :3].tolist(),
        "target_alpha_N": THREE_HALF.alpha.tolist(), "initial_deviation": dev.tolist()}
    assert RP(PAIR, PAIR2, PERIOD).summary()["alpha_max_N"] is None


def test_weights_with_isp_and_for_delta_v():
    p = RP(PAIR, PAIR2, PERIOD, isp=220.0)
    np.testing.assert_allclose(p.propellant_weights(), np.array([1000.0, 100.0]) / (9.80665 * 220),
                               rtol=1e-15)
    assert p.objective_unit() == "kg"
    for isp in (None, 220.0):
        q = RP(PAIR, PAIR2, PERIOD, objective="delta_v", isp=isp)
        np.testing.assert_array_equal(q.propellant_weights(), [1.0, 1.0])
        assert q.objective_unit() == "m/s"
