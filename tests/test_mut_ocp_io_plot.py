"""Trajectory figures of a reconfiguration solution with a vertical axis in km, and on
Axes the caller gives (mutation survivors of issue 13, momex_opt.ocp.io plot_solution):
the drawn vertical data is the Hill coordinate times 1e-3 with "km" in the label.
"""

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from momex_opt.exceptions import InputError  # noqa: E402
from momex_opt.ocp import ReconfigurationSolution  # noqa: E402
from momex_opt.ocp import io as oio  # noqa: E402

from test_mut_ocp_io import _solution  # noqa: E402


def _km_radial():
    s = _solution()
    hill = s.hill.copy()
    hill[:, :, 0] *= 1e3                  # radial x spans km (3 m x 1e3)
    fields = {k: getattr(s, k) for k in ReconfigurationSolution.__dataclass_fields__}
    fields["hill"] = hill
    return ReconfigurationSolution(**fields)


def test_vertical_axis_in_km_on_given_axes():
    s = _km_radial()
    fig, ax = plt.subplots()
    assert oio.plot_solution(s, ax=ax, plane="xz") is fig
    assert ax.get_ylabel() == "x, radial (km)" and ax.get_xlabel() == "z, orbit-normal (m)"
    for i, ln in enumerate(ax.get_lines()):
        np.testing.assert_allclose(ln.get_ydata(), s.hill[:, i, 0] * 1e-3, rtol=1e-15)
        np.testing.assert_allclose(ln.get_xdata(), s.hill[:, i, 2], rtol=1e-15)
    for i in range(s.hill.shape[1]):                 # start and end markers, km too
        for j, k in enumerate((0, -1)):
            np.testing.assert_allclose(ax.collections[2 * i + j].get_offsets(),
                                       [[s.hill[k, i, 2], s.hill[k, i, 0] * 1e-3]], rtol=1e-15)
    plt.close(fig)


def test_trajectory_on_the_wrong_number_of_axes_names_its_kind():
    fig, axes = plt.subplots(2, 1)
    with pytest.raises(InputError) as e:
        oio.plot_solution(_solution(), ax=axes)
    assert e.value.field == "ax"
    assert "plot kind 'trajectory' draws 1 panel(s); give an Axes or None" in str(e.value)
    plt.close(fig)
