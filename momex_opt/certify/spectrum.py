"""Enclosures of the coupling eigenvalues of a modal certificate (numpy/scipy only).

A modal certificate has one 4 x 4 block per eigenvalue of the nondimensional
symmetric coupling ``S / n^2``, ``S = M^-1/2 (D - W) M^-1/2`` (:func:`.models.
symmetric_coupling`). :func:`enclosed_eigenvalues` returns the computed eigenvalues in
ascending order and one number ``delta`` such that, **rigorously**, the k-th smallest
eigenvalue of the *exact* ``S / n^2`` of the stored masses, links, stiffness and ``n``
lies in ``[lam_k - delta, lam_k + delta]`` for every k. Memory is O(N); no N x N matrix
is built unless a connected component of the link graph is not a path (then that
component, at most ``max_dense`` satellites, is handled densely).

How (the link graph is split into connected components; links of zero stiffness
contribute nothing to S and are dropped first, exactly):

Path components (chains): tridiagonal after ordering along the path
    ``lam`` from LAPACK (``scipy.linalg.eigvalsh_tridiagonal``), then *checked* by
    Sturm counts at ``x = lam_k -/+ delta0`` for every k: the number of negative
    pivots ``q_i = (d_i - x) - e_{i-1}^2 / q_{i-1}`` of the LDL^T factorization of
    ``T - x I`` is the number of eigenvalues below x. In floating point the computed
    signs are exactly those of the recurrence for a matrix ``T'`` whose off-diagonal
    squares are ``e_i^2 theta_i``, ``|theta_i - 1| <= gamma_5`` (the roundings of
    ``e^2``, of the division, of ``d - x`` at steps i and i-1 and of the subtraction
    at step i-1 all divide out of the sign; Kahan 1966, Demmel, Dhillon and Ren 1995,
    "On the correctness of some bisection-like parallel eigenvalue algorithms in
    floating point arithmetic"); a zero pivot is handled by IEEE signed zeros and
    infinities as in LAPACK's ``dlaneg`` (the sign bit is counted). So
    ``||T' - T||_2 <= 2 gamma_5 max|e|`` (plus absolute terms for underflow and for a
    quotient that overflows, ``eta`` of :func:`sturm_counts`) and, by Weyl's inequality,
    a count ``#{mu_j(T') < x} <= k`` at ``x = lam_k - delta0`` and ``>= k + 1`` at
    ``x = lam_k + delta0`` put the k-th eigenvalue of T in
    ``[lam_k - delta0 - eta, lam_k + delta0 + eta]``. The counts of one component
    run at its 2 L shifts at once (vectorized over shifts): O(L^2) operations and
    O(L) memory per component of L satellites.
Other components (rings, trees, repeated links): dense, at most ``max_dense``
    ``eigh`` gives ``S_c U ~ U diag(lam)``; with ``E = S_c - U diag(lam) U^T``
    (computed, plus its rounding bound ``gamma_{c+2} |U| |diag(lam)| |U|^T``) and
    ``f >= ||U^T U - I||_2`` (computed plus ``gamma_c ||U||_F^2``), Weyl's inequality
    (S_c vs ``U diag(lam) U^T``) and Ostrowski's theorem (``U diag(lam) U^T`` is
    congruent to ``diag(lam)``, so its k-th eigenvalue is ``theta_k lam_k`` with
    ``theta_k`` in ``[sigma_min(U)^2, sigma_max(U)^2]`` within ``1 -/+ f``) give
    ``|mu_k - lam_k| <= ||E||_F + f |lam_k|`` in sorted order.

The stored data are rounded into ``d``, ``e`` (square roots, products, divisions by
``n^2``): entrywise ``|d_i err| <= gamma_{r+3} d_i`` (r the largest number of links of
a satellite) and ``|e err| <= gamma_5 |e|``, which moves eigenvalues by at most
``max|d err| + 2 max|e err|`` (Weyl) and is added to ``delta``. Sorted pairings with a
common bound per component merge into one sorted pairing with the largest bound.
"""

import numpy as np
import scipy.linalg
import scipy.sparse
import scipy.sparse.csgraph

from ..exceptions import CertificateError

EPS = np.finfo(float).eps
#: first and second trial half-width of the Sturm brackets, relative to ||T||_inf
BRACKET_RTOL = (64 * EPS, 2.0 ** -30)
#: default largest connected component that is not a path (checked densely), satellites
MAX_DENSE_COMPONENT = 2000


def _gamma(k):
    """Higham's gamma_k = k eps / (1 - k eps)."""
    return k * EPS / (1 - k * EPS)


def _components(N, links):
    """(labels, ncomp, is_path per component, size per component) of the link graph."""
    if links.shape[0] == 0:
        return np.arange(N), N, np.ones(N, bool), np.ones(N, int)
    G = scipy.sparse.coo_matrix((np.ones(links.shape[0]), (links[:, 0], links[:, 1])),
                                shape=(N, N)).tocsr()
    ncomp, labels = scipy.sparse.csgraph.connected_components(G, directed=False)
    size = np.bincount(labels, minlength=ncomp)
    nedge = np.bincount(labels[links[:, 0]], minlength=ncomp)
    deg = np.bincount(links.ravel(), minlength=N)
    maxdeg = np.zeros(ncomp, int)
    np.maximum.at(maxdeg, labels, deg)
    # connected with L - 1 edges is a tree; a tree of degree <= 2 is a path (a repeated
    # link counts twice, so it is not a path)
    return labels, ncomp, (nedge == size - 1) & (maxdeg <= 2), size


def _path_order(N, links, labels, comps):
    """Satellites of the path components ``comps``, each contiguous, end to end."""
    deg = np.bincount(links.ravel(), minlength=N) if links.size else np.zeros(N, int)
    want = np.zeros(labels.max(initial=0) + 1, bool)
    want[comps] = True
    cand = np.nonzero(want[labels] & (deg <= 1))[0]          # ends (and isolated nodes)
    lab = labels[cand]
    first = np.unique(lab, return_index=True)[1]
    start = cand[first]                                        # one end per component
    rank = np.empty(want.size, int)
    rank[comps] = np.arange(comps.size)
    start = start[np.argsort(rank[labels[start]], kind="stable")]
    # depth-first order from a virtual root linked to one end of each path: for a path
    # the preorder from an end walks it end to end, component after component
    root = N
    rows = np.concatenate([links[:, 0], np.full(start.size, root)])
    cols = np.concatenate([links[:, 1], start])
    G = scipy.sparse.coo_matrix((np.ones(rows.size), (rows, cols)), shape=(N + 1, N + 1))
    order = scipy.sparse.csgraph.depth_first_order(G.tocsr(), root, directed=False,
                                                   return_predecessors=False)[1:]
    return order


def _entries(masses, links, w, n):
    """Diagonal (N,) and per-link off-diagonal of S / n^2, and their rounding bounds."""
    m = masses
    N = m.size
    n2 = n * n
    d = np.zeros(N)
    for col in (0, 1):
        np.add.at(d, links[:, col], w / m[links[:, col]] / n2)
    # sqrt(m_i) sqrt(m_j), not sqrt(m_i m_j): the product underflows to 0 for tiny masses
    off = -w / (np.sqrt(m[links[:, 0]]) * np.sqrt(m[links[:, 1]])) / n2
    r = int(np.bincount(links.ravel(), minlength=N).max(initial=0))
    err = _gamma(r + 3) * float(np.abs(d).max(initial=0.0)) \
        + 2 * _gamma(5) * float(np.abs(off).max(initial=0.0))
    return d, off, err


def sturm_counts(d, e, shifts):
    """Number of eigenvalues of a symmetric tridiagonal T below each shift.

    Parameters
    ----------
    d : ndarray (L,)
        Diagonal of T.
    e : ndarray (L - 1,)
        Off-diagonal of T; a zero splits T into independent blocks (exactly).
    shifts : ndarray (M,)

    Returns
    -------
    counts : ndarray of int (M,)
        ``#{mu_j(T') < x}`` for each shift x, T' within ``eta`` of T.
    eta : float
        Bound on ``||T' - T||_2`` (see the module docstring).

    Raises
    ------
    CertificateError
        If the recurrence produced a NaN (an off-diagonal square that underflows to 0
        while the pivot before it is 0).

    Notes
    -----
    The pivots are counted by their sign bit, so a pivot ``-0`` counts as negative and
    ``+0`` as positive, with the next pivot ``-/+ inf`` and then ``d - x -/+ 0``: the
    signs of a pivot perturbed by an infinitesimal of the same sign (the IEEE treatment
    of LAPACK's ``dlaneg``), so no pivot needs replacing. Vectorized over the shifts:
    L steps of O(M) work.
    """
    e2 = e * e
    if not (np.all(np.isfinite(e2)) and np.all(np.isfinite(d))):
        raise CertificateError("modal: the coupling S / n^2 overflows when squared "
                               "(masses, stiffness, n): refused")
    x = np.asarray(shifts, float)
    counts = np.zeros(x.size, np.int32)
    q = d[0] - x
    t = np.empty_like(q)
    counts += np.signbit(q)
    for j in range(1, d.size):
        if e2[j - 1] == 0:            # e = 0 splits T: a new block starts at row j
            np.subtract(d[j], x, out=q)
        else:
            np.divide(e2[j - 1], q, out=t)
            np.subtract(d[j], x, out=q)
            np.subtract(q, t, out=q)
        counts += np.signbit(q)
    if np.isnan(q).any():       # cannot happen with finite e^2 (no 0/0, inf/inf)
        raise CertificateError("modal: the Sturm count of the coupling met a NaN: refused")
    # relative backward error of the off-diagonals, plus absolute terms for underflow
    # (|error| <= 2^-1074 per operation) and for a quotient e^2 / q that overflows to inf
    # (the next pivot then misses at most e^2 / DBL_MAX)
    eta = 2.01 * _gamma(5) * float(np.abs(e).max(initial=0.0)) \
        + 4 * 2.0 ** -1000 * (1.0 + float(e2.max(initial=0.0)))
    return counts, eta


def bracket(d, e, lam):
    """Rigorous sorted-pairing bound for candidate eigenvalues ``lam`` of a tridiagonal.

    Returns the smallest ``delta`` of the trials :data:`BRACKET_RTOL` x ``||T||_inf``
    (plus the count's ``eta``) for which Sturm counts put the k-th eigenvalue of T in
    ``[lam_k - delta, lam_k + delta]`` for every k, or None if none does.
    ``lam`` must be ascending.
    """
    L = d.size
    norm = float((np.abs(d) + np.concatenate([[0.0], np.abs(e)])
                  + np.concatenate([np.abs(e), [0.0]])).max(initial=0.0))
    norm = max(norm, 2.0 ** -900)     # a zero matrix (isolated satellites): lam = 0 exactly
    k = np.arange(L)
    for rtol in BRACKET_RTOL:
        delta0 = rtol * norm
        lo, hi = lam - delta0, lam + delta0
        counts, eta = sturm_counts(d, e, np.concatenate([lo, hi]))
        if np.all(counts[:L] <= k) and np.all(counts[L:] >= k + 1):
            # the shifts used are the rounded lo, hi: measure the widths from them
            width = float(np.maximum(lam - lo, hi - lam).max(initial=0.0))
            return width * (1 + 4 * EPS) + eta
    return None


def _path_eigenvalues(d, e):
    """Eigenvalues of one tridiagonal component and a rigorous sorted-pairing bound."""
    if d.size == 1:
        return d.copy(), 0.0
    lam = scipy.linalg.eigvalsh_tridiagonal(d, e)
    delta = bracket(d, e, lam)
    if delta is None:
        raise CertificateError("modal: the coupling eigenvalues could not be enclosed by "
                               "Sturm counts (LAPACK's eigenvalues are off by more than "
                               f"{BRACKET_RTOL[-1]:g} x ||S||): refused")
    return lam, delta


def _dense_eigenvalues(c, d, links, off):
    """Eigenvalues of one non-path component (c satellites, local indices)."""
    S = np.zeros((c, c))
    S[np.arange(c), np.arange(c)] = d
    np.add.at(S, (links[:, 0], links[:, 1]), off)
    np.add.at(S, (links[:, 1], links[:, 0]), off)
    lam, U = np.linalg.eigh(S)
    absU = np.abs(U)
    E = S - (U * lam[None, :]) @ U.T
    rE = float(np.linalg.norm(E)) + _gamma(c + 2) * float(np.linalg.norm(
        (absU * np.abs(lam)[None, :]) @ absU.T))
    f = float(np.linalg.norm(U.T @ U - np.eye(c))) + _gamma(c) * float(np.linalg.norm(U)) ** 2
    if not f < 0.5:
        raise CertificateError(f"modal: eigenvectors far from orthogonal "
                               f"(||U^T U - I|| = {f:.2e})")
    return lam, (rE + f * float(np.abs(lam).max(initial=0.0))) * (1 + 1e-10)


def enclosed_eigenvalues(masses, links, stiffness, n, max_dense=MAX_DENSE_COMPONENT,
                         candidates=None):
    """Eigenvalues of ``S / n^2`` (ascending) and a bound on their error (module doc).

    Parameters
    ----------
    masses : ndarray (N,)
        kg, > 0.
    links : ndarray of int (nlinks, 2)
    stiffness : ndarray (nlinks,)
        alpha / d per link, N/m, >= 0.
    n : float
        Mean motion, rad/s.
    max_dense : int
        Largest connected component that is not a path (refused above, before any
        dense matrix is built).
    candidates : ndarray (N,), optional
        Claimed eigenvalues, ascending (a certificate's ``modal.eigenvalues``). When
        every component is a chain they are bracketed directly by Sturm counts on the
        whole block-tridiagonal ``S / n^2`` (no LAPACK eigenvalues: O(N^2) shift-row
        operations, O(N) memory); otherwise they must lie within ``delta`` of the
        computed ones. Either way the returned ``lam`` are then the candidates.

    Returns
    -------
    lam : ndarray (N,)
        Ascending.
    delta : float
        The k-th smallest eigenvalue of the exact ``S / n^2`` is within ``delta`` of
        ``lam[k]``, for every k.

    Raises
    ------
    CertificateError
        A non-path component above ``max_dense`` satellites, a failed enclosure, or
        candidates that are not the eigenvalues.
    """
    m = np.asarray(masses, float)
    N = m.size
    links = np.asarray(links, int).reshape(-1, 2)
    w = np.asarray(stiffness, float).reshape(-1)
    keep = w > 0
    links, w = links[keep], w[keep]
    d, off, err = _entries(m, links, w, float(n))
    labels, ncomp, is_path, size = _components(N, links)
    big = np.nonzero(~is_path & (size > max_dense))[0]
    if big.size:
        raise CertificateError(f"modal: a connected component of {int(size[big[0]])} "
                               f"satellites is not a chain; its check is dense, limit "
                               f"{max_dense} (raise max_dense_states to check it)")
    if candidates is not None:
        candidates = np.asarray(candidates, float)
        if candidates.shape != (N,) or np.any(np.diff(candidates) < 0):
            raise CertificateError(f"modal.eigenvalues: {N} ascending numbers expected")
    paths = np.nonzero(is_path)[0]
    dd, e, ends = _path_tridiagonal(N, links, labels, paths, size, d, off)
    if candidates is not None and paths.size == ncomp:
        delta = bracket(dd, e, candidates)
        if delta is None:
            raise CertificateError("modal.eigenvalues are not the eigenvalues of the "
                                   "coupling S / n^2 of modal.masses, links, stiffness and "
                                   f"n (Sturm counts, within {BRACKET_RTOL[-1]:g} x ||S||)")
        return candidates, delta + err
    lams, delta = [], 0.0
    for a, b in zip(ends[:-1], ends[1:]):
        lam_c, dl = _path_eigenvalues(dd[a:b], e[a:b - 1])
        lams.append(lam_c)
        delta = max(delta, dl)
    for c in np.nonzero(~is_path)[0]:
        nodes = np.nonzero(labels == c)[0]
        local = np.full(N, -1)
        local[nodes] = np.arange(nodes.size)
        lk = np.nonzero(labels[links[:, 0]] == c)[0]
        lam_c, dl = _dense_eigenvalues(nodes.size, d[nodes], local[links[lk]], off[lk])
        lams.append(lam_c)
        delta = max(delta, dl)
    lam = np.sort(np.concatenate(lams)) if lams else np.zeros(0)
    if candidates is not None:
        if not np.all(np.abs(candidates - lam) <= delta):
            raise CertificateError("modal.eigenvalues are not the eigenvalues of the "
                                   "coupling S / n^2 of modal.masses, links, stiffness and n")
        return candidates, 2 * delta + err
    return lam, delta + err


def _path_tridiagonal(N, links, labels, paths, size, d, off):
    """The path components as one block-tridiagonal (d, e; e = 0 between components)
    and the component boundaries ``ends`` in it."""
    if not paths.size:
        return np.zeros(0), np.zeros(0), np.zeros(1, int)
    order = _path_order(N, links, labels, paths)
    rank = np.full(N, -1)
    rank[order] = np.arange(order.size)
    # link (i, j) of a path joins consecutive ranks r and r + 1
    lk = np.nonzero(rank[links[:, 0]] >= 0)[0]
    ri, rj = rank[links[lk, 0]], rank[links[lk, 1]]
    e = np.zeros(max(order.size - 1, 0))
    e[np.minimum(ri, rj)] = off[lk]
    # each component is contiguous in the depth-first order (in whatever order they come)
    lab = labels[order]
    ends = np.concatenate([[0], np.nonzero(lab[1:] != lab[:-1])[0] + 1, [order.size]])
    if ends.size - 1 != paths.size:
        raise CertificateError("modal: the chains of the link graph could not be ordered")
    return d[order], e, ends
