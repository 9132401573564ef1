"""The long-form table of a reconfiguration solution has one plain row index, 0 to
rows - 1, over its blocks (mutation survivors of issue 13, momex_opt.ocp.io
solution_to_dataframe): a repeated index would make ``df.loc[k]`` return several rows.
"""

import numpy as np

from momex_opt.ocp import io as oio

from test_mut_ocp_io import K, L, N, _solution


def test_row_index_runs_over_all_blocks():
    df = oio.solution_to_dataframe(_solution())
    rows = (K + 1) * 6 * N + K * (3 * N + L)
    assert df.index.is_unique
    np.testing.assert_array_equal(df.index.to_numpy(), np.arange(rows))
    assert df.loc[rows - 1, "quantity"] == "alpha"
