"""Reading a campaign back: the table, summary statistics with intervals, plots.

Intervals
---------
A probability (of success, of staying within a tolerance) is estimated by the share of
runs, with the Wilson score interval (:func:`wilson_interval`): with ``p = k/n`` and
``z`` the two-sided normal quantile,

    centre = (p + z^2 / 2n) / (1 + z^2 / n)
    half   = z sqrt(p (1 - p) / n + z^2 / 4n^2) / (1 + z^2 / n),

which, unlike the normal interval, stays inside [0, 1] and is not empty at k = 0 or
k = n (Wilson 1927; Brown, Cai and DasGupta 2001 recommend it for n < 40 too). A mean
gets the Student-t interval; quantiles are reported as they are.
"""

import math
from pathlib import Path

import numpy as np

from .._validate import integer_value, shown
from ..exceptions import InputError
from . import store

#: Figures of merit the plots and the summary show by default.
FIGURES = ("max_inplane_dev_m", "max_abs_dev_z_m", "delta_v_total_m_s", "min_pair_distance_m")


def wilson_interval(k, n, confidence=0.95):
    """Wilson score interval of a binomial proportion (module docstring).

    Parameters
    ----------
    k : int
        Successes, ``0 <= k <= n``.
    n : int
        Trials, ``n >= 1``.
    confidence : float
        Two-sided confidence level in (0, 1).

    Returns
    -------
    (float, float)
        Lower and upper bound.
    """
    from scipy.stats import norm

    for name, v in (("k", k), ("n", n)):
        if integer_value(v) is None:
            raise InputError(f"{name} = {shown(v)!r}: must be an integer", field=name)
    # Python ints from here on: numpy counts overflowed 4 n^2 (int64) and gave (0, 1)
    k, n = integer_value(k), integer_value(n)
    if n > 2**500:            # 4 n^2 would not convert to a float (OverflowError)
        raise InputError(f"n = <an integer of {n.bit_length()} bits>: too large", field="n")
    if not (n >= 1 and 0 <= k <= n):
        raise InputError(f"k = {shown(k)}, n = {shown(n)}: need n >= 1 and 0 <= k <= n",
                         field="k")
    if not (isinstance(confidence, (int, float)) and 0 < confidence < 1):
        raise InputError(f"confidence = {shown(confidence)!r}: must be in (0, 1)",
                         field="confidence")
    z = float(norm.ppf(0.5 + confidence / 2))
    p = k / n
    den = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / den
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    # the edges are exact: at k = 0 the interval starts at 0, at k = n it ends at 1
    # (centre -+ half loses a few ulps there: 0.9999999999999998 at k = n = 1e9)
    lo = 0.0 if k == 0 else max(0.0, centre - half)
    hi = 1.0 if k == n else min(1.0, centre + half)
    return lo, hi


class CampaignResult:
    """A campaign folder read back (``momex_opt.campaign.store`` layout).

    Parameters
    ----------
    folder : str or pathlib.Path
    already_finished : bool
        Set by :meth:`Campaign.run` when it found the campaign finished and ran nothing.

    Attributes
    ----------
    folder : pathlib.Path
    spec : dict
        The stored spec (``campaign.json``).
    manifest : dict or None
        ``manifest.json`` (None while unfinished).
    table : pyarrow.Table or None
        Every row written so far, sorted by run.
    """

    def __init__(self, folder, already_finished=False):
        self.folder = Path(folder)
        if not (self.folder / store.SPEC_NAME).is_file():
            raise InputError(f"folder = {str(folder)!r}: not a campaign folder (no "
                             f"{store.SPEC_NAME})", field="folder")
        self.spec = store.read_spec(self.folder)
        self.manifest = store.read_manifest(self.folder, self.spec)
        self.table = store.read_table(self.folder)
        if self.manifest is not None:
            runs = [] if self.table is None else self.table.column("run").to_pylist()
            store.check_complete(self.folder, runs, self.manifest["runs_total"])
        self.already_finished = bool(already_finished)

    @property
    def finished(self):
        """True once the manifest is written (every run done)."""
        return self.manifest is not None

    @property
    def nrows(self):
        return 0 if self.table is None else self.table.num_rows

    def to_pandas(self):
        """The rows as a pandas DataFrame, one per run (column meanings:
        :func:`momex_opt.campaign.runner.columns`), plus ``delta_v_total_m_s``."""
        import pandas as pd

        if self.table is None:
            return pd.DataFrame(columns=[c for c, _ in self.spec["columns"]])
        df = self.table.to_pandas()
        dv = [c for c in df.columns if c.startswith("delta_v_m_s_")]
        df["delta_v_total_m_s"] = df[dv].sum(axis=1, min_count=1)
        return df

    def __repr__(self):
        state = "finished" if self.finished else "unfinished"
        return f"CampaignResult({str(self.folder)!r}, {self.nrows} rows, {state})"

    # ---------------------------------------------------------------- statistics
    def probability(self, column="max_inplane_dev_m", below=None, confidence=0.95,
                    by_point=True):
        """Share of runs that completed with ``column <= below`` (or just completed,
        ``below=None``), with its Wilson interval.

        Parameters
        ----------
        column : str
            A figure of merit (m, m/s, ...; see :meth:`to_pandas`).
        below : float, optional
            Threshold in the column's unit.
        confidence : float
        by_point : bool
            One entry per sweep point (else one over all rows).

        Returns
        -------
        list of dict
            ``point``, the sweep settings, ``n``, ``k``, ``p``, ``low``, ``high``.
        """
        df = self.to_pandas()
        if column not in df.columns:
            raise InputError(f"column = {column!r}: not a column of this campaign",
                             field="column")
        if below is not None and (isinstance(below, (bool, np.bool_)) or not isinstance(
                below, (int, float, np.integer, np.floating)) or math.isnan(below)):
            raise InputError(f"below = {below!r}: must be a number (the threshold, in the "
                             f"column's unit) or None", field="below")
        groups = df.groupby("point") if by_point else [(None, df)]
        out = []
        for point, g in groups:
            ok = g["success"].to_numpy(bool)
            if below is not None:
                ok = ok & (g[column].to_numpy(float) <= below)
            k, n = int(ok.sum()), int(len(g))
            lo, hi = wilson_interval(k, n, confidence)
            entry = {"point": None if point is None else int(point)}
            if point is not None:
                entry.update(self.spec["points"][int(point)])
            entry.update(n=n, k=k, p=k / n, low=lo, high=hi, confidence=confidence,
                         column=column, below=below)
            out.append(entry)
        return out

    def summary(self, confidence=0.95, figures=FIGURES):
        """Per sweep point: run counts, statuses, P(success) and (with a tolerance)
        P(within tolerance) with Wilson intervals, and for each figure of merit over
        the completed runs its mean with a t interval, median, 95th percentile, max.

        Returns
        -------
        list of dict
        """
        from scipy.stats import t as student

        df = self.to_pandas()
        tol = self.spec["spec"].get("tolerance")
        out = []
        for point, g in df.groupby("point"):
            n = len(g)
            entry = {"point": int(point), **self.spec["points"][int(point)], "runs": n,
                     "status_counts": {str(k): int(v) for k, v in
                                       g["status"].value_counts().sort_index().items()}}
            k = int(g["success"].sum())
            entry["p_success"] = (k / n, *wilson_interval(k, n, confidence))
            if tol is not None:
                kt = int(g["within_tolerance"].fillna(False).astype(bool).sum())
                entry["tolerance_m"] = tol
                entry["p_within_tolerance"] = (kt / n, *wilson_interval(kt, n, confidence))
            done = g[g["success"]]
            for f in figures:
                v = done[f].to_numpy(float) if f in done else np.zeros(0)
                v = v[np.isfinite(v)]
                if v.size == 0:
                    entry[f] = None
                    continue
                mean = float(v.mean())
                half = (float(student.ppf(0.5 + confidence / 2, v.size - 1)
                              * v.std(ddof=1) / math.sqrt(v.size)) if v.size > 1 else math.nan)
                entry[f] = {"mean": mean, "mean_low": mean - half, "mean_high": mean + half,
                            "median": float(np.median(v)),
                            "p95": float(np.percentile(v, 95)), "max": float(v.max())}
            out.append(entry)
        return out

    # --------------------------------------------------------------------- plots
    def plot_ecdf(self, column="max_inplane_dev_m", threshold=None, ax=None, log=None):
        """Empirical CDF of a figure of merit over the completed runs, one curve per
        sweep point: the height at x is the share of all the point's runs that
        completed with ``column <= x`` (threshold as a vertical line). ``log``: a
        logarithmic x axis (default: when the positive values span more than 20x).
        Returns the Figure."""
        import matplotlib.pyplot as plt

        df = self.to_pandas()
        fig, ax = (plt.subplots(figsize=(6, 4)) if ax is None else (ax.figure, ax))
        for point, g in df.groupby("point"):
            v = np.sort(g.loc[g["success"], column].to_numpy(float))
            if v.size:
                ax.step(v, np.arange(1, v.size + 1) / len(g), where="post",
                        label=self._label(point))
        if threshold is not None:
            ax.axvline(threshold, color="k", ls="--", lw=1)
        v = df.loc[df["success"], column].to_numpy(float)
        v = v[np.isfinite(v)]
        if log is None:
            log = bool(v.size and v.min() > 0 and v.max() > 20 * v.min())
        if log:
            ax.set_xscale("log")
        ax.set_xlabel(column)
        ax.set_ylabel("fraction of runs (completed, <= x)")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        return fig

    def plot_histogram(self, column="max_inplane_dev_m", bins=30, ax=None):
        """Histogram of a figure of merit over the completed runs, per sweep point."""
        import matplotlib.pyplot as plt

        df = self.to_pandas()
        fig, ax = (plt.subplots(figsize=(6, 4)) if ax is None else (ax.figure, ax))
        for point, g in df.groupby("point"):
            v = g.loc[g["success"], column].to_numpy(float)
            v = v[np.isfinite(v)]
            if v.size:
                ax.hist(v, bins=bins, histtype="step", label=self._label(point))
        ax.set_xlabel(column)
        ax.set_ylabel("runs")
        ax.legend(fontsize=7)
        return fig

    def plot_scatter(self, column="max_inplane_dev_m", inputs=None, point=None):
        """A figure of merit against each dispersed input (one panel per input column
        that varies), one colour per sweep point (or only ``point``), completed runs as
        dots, failed runs as crosses at the bottom."""
        import matplotlib.pyplot as plt

        df = self.to_pandas()
        if point is not None:
            df = df[df["point"] == point]
        if inputs is None:
            prefixes = ("init_", "mass_kg_", "separation_m_", "inclination_deg",
                        "alpha_bias_rel_")
            inputs = [c for c in df.columns if c.startswith(prefixes)
                      and df[c].nunique() > 1]
        if not inputs:
            fig, ax = plt.subplots(figsize=(4, 3))
            ax.text(0.5, 0.5, "no dispersed input", ha="center", va="center")
            return fig
        ncol = min(4, len(inputs))
        nrow = -(-len(inputs) // ncol)
        fig, axes = plt.subplots(nrow, ncol, figsize=(3.2 * ncol, 2.6 * nrow), squeeze=False)
        y_all = df[column].to_numpy(float)
        ok_all = df["success"].to_numpy(bool)
        bottom = np.nanmin(y_all[ok_all]) if ok_all.any() else 0.0
        for ax, c in zip(axes.ravel(), inputs):
            for p, g in df.groupby("point"):
                ok = g["success"].to_numpy(bool)
                x, y = g[c].to_numpy(float), g[column].to_numpy(float)
                line, = ax.plot(x[ok], y[ok], ".", ms=3, label=self._label(p))
                if (~ok).any():
                    ax.plot(x[~ok], np.full((~ok).sum(), bottom), "x", ms=4,
                            color=line.get_color())
            ax.set_xlabel(c, fontsize=7)
            ax.tick_params(labelsize=6)
            if bottom > 0 and np.nanmax(y_all) > 20 * bottom:
                ax.set_yscale("log")
        for ax in axes.ravel()[len(inputs):]:
            ax.axis("off")
        axes[0, 0].set_ylabel(column, fontsize=7)
        if df["point"].nunique() > 1:
            axes[0, 0].legend(fontsize=6)
        fig.tight_layout()
        return fig

    def _label(self, point):
        p = self.spec["points"][int(point)]
        return ", ".join(f"{k} = {v:g}" for k, v in p.items()) or "all runs"

    def save_plots(self, folder=None, column="max_inplane_dev_m", threshold=None):
        """Write ``ecdf.png``, ``histogram.png`` and ``scatter.png`` (new files) into
        ``folder`` (default: the campaign folder); returns their paths."""
        from ..results import save_figure

        folder = self.folder if folder is None else Path(folder)
        return [save_figure(self.plot_ecdf(column, threshold), folder / "ecdf.png"),
                save_figure(self.plot_histogram(column), folder / "histogram.png"),
                save_figure(self.plot_scatter(column), folder / "scatter.png")]
