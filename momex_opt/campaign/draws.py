"""The inputs of each run, drawn from its own seeded stream.

Streams
-------
Run ``i`` of a campaign with ``runs`` runs per sweep point is sample ``s = i % runs`` of
point ``i // runs``. Its stream is the ``s``-th child of the root seed,
``SeedSequence(seed).spawn(runs)[s]`` (built directly as
``SeedSequence(seed, spawn_key=(s,))``, so any run is drawn alone, in O(1)), and that
stream has two children: ``(s, 0)`` for the inputs below and ``(s, 1)`` for the actuator
noise of :class:`~momex_opt.campaign.noise.NoisyController`. Every sweep point flies
the same draws (common random numbers: differences between points are not blurred by
different draws). Nothing depends on the worker, the order of runs, or a restart.

Draw order (fixed; the stream of one input never shifts another's)
------------------------------------------------------------------
1. ``(N, 6)`` standard normals: initial Hill-frame error ``e * initial_sigma``, m, m/s;
2. ``N`` standard normals: masses ``m_i (1 + mass_rel_sigma e_i)``, kg;
3. ``L`` standard normals: link lengths ``d_l (1 + separation_rel_sigma e_l)``, m;
4. one uniform on [0, 1): inclination ``low + (high - low) u``, degrees;
5. ``L`` standard normals: force bias ``alpha_bias_rel e_l`` (relative), per link.

A dispersed formation is a new equilibrium (:func:`disperse`): every z-axis chain is
rebuilt from its dispersed masses and link lengths with
:func:`~momex_opt.formation.chain_equilibrium` (Eq. 17-18, centre of mass back on the
reference), and the result re-checks Eq. (3). A draw without one (a mass or a length
drawn <= 0) is a failed run, not an error of the campaign.
"""

import math
from dataclasses import dataclass

import numpy as np

from .._validate import integer_value
from ..exceptions import InputError
from ..formation import Equilibrium, chain_equilibrium


def run_stream(seed, sample):
    """The SeedSequence of sample ``sample``: ``SeedSequence(seed).spawn(runs)[sample]``."""
    return np.random.SeedSequence(seed, spawn_key=(int(sample),))


def input_stream(seed, sample):
    """Child 0 of :func:`run_stream`: the inputs of the run."""
    return np.random.SeedSequence(seed, spawn_key=(int(sample), 0))


def noise_stream(seed, sample):
    """Child 1 of :func:`run_stream`: the actuator noise of the run."""
    return np.random.SeedSequence(seed, spawn_key=(int(sample), 1))


@dataclass(frozen=True, eq=False)
class RunInputs:
    """What was drawn for one sample (SI).

    Attributes
    ----------
    sample : int
    initial : ndarray, shape (N, 6)
        Initial Hill-frame error, m and m/s.
    masses : ndarray, shape (N,)
        kg.
    separations : ndarray, shape (L,)
        Link lengths, m.
    inclination : float
        rad.
    alpha_bias : ndarray, shape (L,)
        Relative force bias per link.
    """

    sample: int
    initial: np.ndarray
    masses: np.ndarray
    separations: np.ndarray
    inclination: float
    alpha_bias: np.ndarray


def draw_inputs(campaign, sample):
    """Draw the inputs of ``sample`` (module docstring for the order and the laws).

    Parameters
    ----------
    campaign : Campaign
    sample : int
        ``0 <= sample < campaign.runs``.

    Returns
    -------
    RunInputs
    """
    if integer_value(sample) is None or not 0 <= integer_value(sample) < campaign.runs:
        raise InputError(f"sample = {sample!r}: must be an integer in 0..{campaign.runs - 1}",
                         field="sample")
    sample = integer_value(sample)
    eq = campaign.nominal_equilibrium
    d = campaign.dispersions
    N, L = eq.nsats, eq.nlinks
    rng = np.random.default_rng(input_stream(campaign.seed, sample))
    e0 = rng.standard_normal((N, 6))
    em = rng.standard_normal(N)
    es = rng.standard_normal(L)
    u = rng.random()
    eb = rng.standard_normal(L)
    lo, hi = d.inclination_deg
    return RunInputs(sample=int(sample), initial=e0 * np.asarray(d.initial_sigma),
                     masses=eq.masses * (1.0 + d.mass_rel_sigma * em),
                     separations=eq.separations * (1.0 + d.separation_rel_sigma * es),
                     inclination=math.radians(lo + (hi - lo) * u),
                     alpha_bias=d.alpha_bias_rel * eb)


def chain_layout(eq, field="separation_rel_sigma"):
    """The z-axis chains of ``eq`` with their links, for :func:`disperse`.

    Returns
    -------
    list of (ndarray of int, ndarray of int)
        Per chain, its satellites from the top down and the indices of its links from
        the top down (link k joins members k and k+1).

    Raises
    ------
    InputError
        The formation is not made of z-axis chains (members off x = 0, or at different
        along-track locations, or a link that is not between z-neighbours): masses and
        link lengths cannot then be dispersed by rebuilding chains.
    """
    pos = eq.positions
    pairs = {frozenset((int(i), int(j))): l for l, (i, j) in enumerate(eq.links)}
    used = set()
    out = []
    for members in eq.chains():
        if np.abs(pos[members, 0]).max() > 0 or np.ptp(pos[members, 1]) > 0:
            raise InputError(f"{field}: mass and separation dispersions rebuild z-axis "
                             f"chains (Eq. 17-18); satellites {members.tolist()} are not on "
                             f"one (x = 0, one along-track location)", field=field)
        links = []
        for a, b in zip(members[:-1], members[1:]):
            key = frozenset((int(a), int(b)))
            if key not in pairs:
                raise InputError(f"{field}: satellites {int(a)} and {int(b)} are neighbours "
                                 f"on a chain without a link between them: not a z-axis "
                                 f"chain of Eq. (17)", field=field)
            links.append(pairs[key])
        used.update(links)
        out.append((np.asarray(members), np.asarray(links, dtype=int)))
    if len(used) != eq.nlinks:
        raise InputError(f"{field}: {eq.nlinks - len(used)} link(s) carry no force or join "
                         f"satellites that are not z-neighbours: not a formation of z-axis "
                         f"chains", field=field)
    return out


def disperse(eq, masses, separations):
    """The equilibrium of ``eq``'s chains with new masses and link lengths.

    Parameters
    ----------
    eq : Equilibrium
        Nominal formation of z-axis chains (:func:`chain_layout`).
    masses : array_like, shape (N,)
        kg.
    separations : array_like, shape (L,)
        Link lengths, m, in the order of ``eq.links``.

    Returns
    -------
    Equilibrium
        Same links; each chain rebuilt at its own along-track location with its centre
        of mass on the reference (Eq. 17-18), re-checked against Eq. (3).

    Raises
    ------
    InputError
        A mass or a length <= 0, or a formation not made of z-axis chains.
    """
    masses = np.asarray(masses, dtype=float)
    separations = np.asarray(separations, dtype=float)
    pos = np.zeros_like(eq.positions)
    alpha = np.zeros(eq.nlinks)
    for members, links in chain_layout(eq):
        c = chain_equilibrium(masses[members], separations[links], eq.orbit,
                              y=float(eq.positions[members[0], 1]))
        pos[members] = c.positions
        alpha[links] = c.alpha
    return Equilibrium(masses, pos, np.array(eq.links), alpha, eq.orbit)
