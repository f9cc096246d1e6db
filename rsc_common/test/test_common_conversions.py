"""rsc_common.conversions: the named-vector reordering the nodes share."""

from __future__ import annotations

import numpy as np

from rsc_common.conversions import NamedOrder


def test_named_order_reorders_and_names_what_is_wrong() -> None:
    o = NamedOrder(("a", "b", "c"), "joint state", "positions")
    q, why = o.reorder(["c", "a", "b", "extra"], [3.0, 1.0, 2.0, 9.0])
    assert why == "" and np.array_equal(q, [1.0, 2.0, 3.0])
    q2, _ = o.reorder(("c", "a", "b", "extra"), [30.0, 10.0, 20.0, 90.0])  # cached index, new values
    assert np.array_equal(q2, [10.0, 20.0, 30.0])
    assert o.reorder(["a", "b"], [1.0]) == (None, "joint state with 2 names but 1 positions")
    assert o.reorder(["a", "c"], [1.0, 3.0]) == (None, "joint state lacks joints ['b']")
    assert o.reorder(["a", "b", "c"], [1.0, np.nan, 3.0]) == (None, "joint state with non-finite positions")
