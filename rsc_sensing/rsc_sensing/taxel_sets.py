"""Taxel sets of one pad layout as Python ``int`` bit sets (ROS-free).

A pad's taxel set is an ``int`` whose bit ``r * cols + c`` is taxel (r, c); connected
components and dilations are then a handful of integer shifts, which keeps 12 pads well
inside a fraction of a millisecond.
"""

from __future__ import annotations

import numpy as np


class TaxelGrid:
    """Bit-set operations on a rows x cols taxel grid (row-major bit order).

    Attributes
    ----------
    rows, cols, n : int
        Grid shape and taxel count.
    row_first, row_last, col_first, col_last : int
        Bit sets of the four border rows / columns.
    """

    def __init__(self, rows: int, cols: int) -> None:
        self.rows, self.cols = rows, cols
        self.n = rows * cols
        self._full = (1 << self.n) - 1
        col0 = sum(1 << (r * cols) for r in range(rows))
        self._not_col0 = self._full & ~col0
        self._not_col_last = self._full & ~(col0 << (cols - 1))
        self.row_first = (1 << cols) - 1
        self.row_last = self.row_first << ((rows - 1) * cols)
        self.col_first = col0
        self.col_last = col0 << (cols - 1)
        self._nbytes = (self.n + 7) // 8

    def dilate(self, b: int) -> int:
        """8-neighbourhood dilation of a taxel bit set."""
        h = b | ((b << 1) & self._not_col0) | ((b >> 1) & self._not_col_last)
        return (h | (h << self.cols) | (h >> self.cols)) & self._full

    def components(self, m: int) -> list[int]:
        """8-connected components of bit set ``m``, lowest taxel first."""
        out: list[int] = []
        while m:
            f = m & -m
            while True:
                g = self.dilate(f) & m
                if g == f:
                    break
                f = g
            out.append(f)
            m &= ~f
        return out

    def to_bits(self, mask: np.ndarray) -> int:
        """Bit set of a boolean array of shape (rows, cols) or (rows * cols,)."""
        return int.from_bytes(np.packbits(mask.ravel(), bitorder="little").tobytes(), "little")

    def to_mask(self, b: int) -> np.ndarray:
        """Boolean array, shape (rows * cols,), of bit set ``b``."""
        raw = np.frombuffer(b.to_bytes(self._nbytes, "little"), dtype=np.uint8)
        return np.unpackbits(raw, bitorder="little", count=self.n).astype(bool)

    def to_masks(self, bits: list[int]) -> np.ndarray:
        """Boolean array, shape (len(bits), rows * cols), of several bit sets at once."""
        raw = b"".join(b.to_bytes(self._nbytes, "little") for b in bits)
        arr = np.frombuffer(raw, dtype=np.uint8).reshape(len(bits), self._nbytes)
        return np.unpackbits(arr, axis=1, bitorder="little", count=self.n).astype(bool)
