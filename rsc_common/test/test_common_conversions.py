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


def test_stamp_to_sec_needs_no_ros_and_takes_any_stamp():
    """The cores and the bag tools convert stamps of decoded bag messages too: the module
    imports without builtin_interfaces or rclpy, and only sec_to_stamp builds a message."""
    import subprocess
    import sys

    code = (
        "import sys\n"
        "class Block:\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in ('builtin_interfaces', 'rclpy'):\n"
        "            raise ImportError('blocked: ' + name)\n"
        "sys.meta_path.insert(0, Block())\n"
        "from types import SimpleNamespace\n"
        "from rsc_common.conversions import stamp_to_sec, stamp_to_ns\n"
        "s = SimpleNamespace(sec=12, nanosec=345_000_000)\n"
        "print(stamp_to_sec(s), stamp_to_ns(s))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["12.345", "12345000000"]
