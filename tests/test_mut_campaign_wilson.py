"""wilson_interval's refusals and edges, each asserted at its bound (mutants of the
thirteenth pass, docs/mutation_report.md). The values are checked against scipy in
tests/test_campaign.py; these pin what scipy does not: the field named, the count limit
(4 n^2 must convert to a float), the open confidence interval and the exact edges."""

import pytest

from momex_opt.campaign import wilson_interval
from momex_opt.exceptions import InputError


@pytest.mark.parametrize("k, n, field, message", [
    (1, 2.5, "n", "n = 2.5: must be an integer"),
    (1.0, 2, "k", "k = 1.0: must be an integer"),
    (True, 2, "k", "k = True: must be an integer"),
    (0, 2**500 + 1, "n", "n = <an integer of 501 bits>: too large"),
    (0, 3**500, "n", "n = <an integer of 793 bits>: too large"),
], ids=["n-float", "k-float", "k-bool", "n-limit", "n-3**500"])
def test_counts_are_refused_by_name(k, n, field, message):
    with pytest.raises(InputError) as e:
        wilson_interval(k, n)
    assert e.value.field == field and str(e.value) == message


def test_the_largest_count_is_accepted():
    lo, hi = wilson_interval(0, 2**500)
    assert lo == 0.0 and 0.0 < hi < 1e-140


@pytest.mark.parametrize("confidence, ok", [(0, False), (0.0, False), (1.0, False),
                                            (1e-300, True), (0.999999, True)])
def test_confidence_is_open_at_both_ends(confidence, ok):
    if ok:
        lo, hi = wilson_interval(3, 7, confidence)
        assert 0.0 < lo <= 3 / 7 <= hi < 1.0
    else:
        with pytest.raises(InputError) as e:
            wilson_interval(3, 7, confidence)
        assert e.value.field == "confidence"
        assert str(e.value) == f"confidence = {confidence!r}: must be in (0, 1)"


def test_the_edges_are_exact():
    # centre - half at k = 0 is a few ulps above 0 for n = 3, 6, 7, 12, ... (360 of the
    # first 2000 counts); the interval starts at exactly 0 there, and ends at exactly 1
    # at k = n
    for n in range(1, 200):
        assert wilson_interval(0, n)[0] == 0.0
        assert wilson_interval(n, n)[1] == 1.0
