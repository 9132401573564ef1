"""Reconfiguration solution figures and files, second pass of mutation survivors (issue 13,
momex_opt.ocp.io): each refusal by its own message naming the field and the plot kind.

No solver runs: the hand-built solution of tests/test_mut_ocp_io.py.
"""

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from momex_opt.exceptions import InputError  # noqa: E402
from momex_opt.ocp import io as oio  # noqa: E402

from test_mut_ocp_io import _solution  # noqa: E402


@pytest.mark.parametrize("kind, count, wrong", [("alpha", 1, 2), ("thrust", 3, 2)])
def test_wrong_number_of_axes_names_the_plot_kind(kind, count, wrong):
    fig, axes = plt.subplots(wrong, 1)
    with pytest.raises(InputError) as e:
        oio.plot_solution(_solution(), kind=kind, ax=axes)
    assert e.value.field == "ax"
    what = "an Axes" if count == 1 else f"a sequence of {count} Axes"
    assert f"plot kind {kind!r} draws {count} panel(s); give {what} or None" in str(e.value)
    plt.close(fig)


def test_dataset_index_coordinates_are_the_positions():
    # every dimension is indexed by its own coordinate of the same name: node 0..K,
    # interval 0..K-1, satellite 0..N-1, link 0..L-1 (int64), state and axis by name
    import numpy as np

    from test_mut_ocp_io import K, L, N

    ds = oio.solution_to_xarray(_solution())
    for dim, size in (("node", K + 1), ("interval", K), ("satellite", N), ("link", L)):
        assert dim in ds.indexes, dim
        idx = ds.indexes[dim]
        assert idx.dtype == np.int64 and idx.tolist() == list(range(size))
    assert ds.indexes["state"].tolist() == ["x", "y", "z", "vx", "vy", "vz"]
    assert ds.indexes["axis"].tolist() == ["x", "y", "z"]
    assert sorted(ds.coords) == ["axis", "interval", "link", "node", "satellite", "state",
                                 "state_units"]


@pytest.mark.parametrize("kind", ["trajectory", "alpha", "thrust"])
def test_legend_and_title_sizes_and_the_best_location(kind):
    # a style that moves legends elsewhere does not move this one: loc="best" (code 0)
    with matplotlib.rc_context({"legend.loc": "upper right", "legend.fontsize": 12,
                                "axes.titlesize": 14}):
        fig = oio.plot_solution(_solution(), kind=kind)
        ax = fig.axes[0]
        leg = ax.get_legend()
        assert leg._loc == 0
        assert {t.get_fontsize() for t in leg.get_texts()} == {7.0}
        assert ax.title.get_fontsize() == 9.0
    plt.close(fig)


def test_tight_layout_only_on_a_new_figure():
    defaults = matplotlib.rcParamsDefault
    fig = oio.plot_solution(_solution(), kind="thrust")
    # tight_layout moved the subplot box of the figure it made
    assert fig.subplotpars.left != defaults["figure.subplot.left"]
    plt.close(fig)
    # a caller's figure keeps its own layout
    with matplotlib.rc_context({"figure.subplot.left": 0.3, "figure.subplot.bottom": 0.2}):
        own, ax = plt.subplots()
        oio.plot_solution(_solution(), ax=ax)
        assert (own.subplotpars.left, own.subplotpars.bottom) == (0.3, 0.2)
    plt.close(own)


def _extra_label(ds, dim, size):
    """Every variable on ``dim`` padded to ``size`` entries along it, while the
    coordinate named ``dim`` keeps its right labels on a dimension of its own: the label
    check passes, the shape check does not."""
    import numpy as np

    names = ds[dim].values
    on_dim = [k for k, v in ds.data_vars.items() if dim in v.dims]
    drop = [dim, "state_units"] if dim == "state" else [dim]
    old = {k: ds[k] for k in on_dim}
    ds = ds.drop_vars(drop + on_dim)
    for k, v in old.items():
        ax = v.dims.index(dim)
        shape = list(v.shape)
        shape[ax] = size - shape[ax]
        ds[k] = (v.dims, np.concatenate([v.values, np.zeros(shape)], axis=ax), v.attrs)
    return ds.assign_coords({dim: ((dim + "_labels",), names)})


@pytest.mark.parametrize("dim, size", [("state", 7), ("axis", 4)])
def test_a_file_with_extra_states_or_axes_is_refused(tmp_path, dim, size):
    from test_mut_ocp_io import _refused, _rewrite

    good = tmp_path / "good.nc"
    _solution().save(good)
    path = _rewrite(good, tmp_path, lambda ds: _extra_label(ds, dim, size))
    _refused(path, "'hill' must have 6 states and 'thrust' 3 axes")
