"""Flat float64 vectors laid out from one declaration, and the scratch vector the filters share.

A :class:`Layout` is an ordered list of (name, size) fields laid end to end: each field's offset is the sum
of the sizes before it, the vector's size the sum of them all, computed when the module is imported. A
kernel module unpacks the offsets into plain int module constants (``A_Q, A_B, ... = AHRS_STATE_LAYOUT.offsets``),
which numba freezes into the compiled code as compile-time constants; a field added to a declaration moves
the fields after it, and no offset is numbered by hand.

A 3x3 or 6x6 matrix is one field of 9 or 36 entries, stored row by row.
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["Field", "Layout", "WORK", "WORK_LAYOUT"]


@dataclass(frozen=True)
class Field:
    """One field of a layout: ``size`` entries from ``offset``."""

    name: str
    offset: int
    size: int

    @property
    def end(self) -> int:
        return self.offset + self.size


class Layout:
    """The offsets of ``fields`` ((name, size), in order) in one flat vector, and its ``size``."""

    def __init__(self, *fields: tuple[str, int]) -> None:
        out: list[Field] = []
        at = 0
        for name, size in fields:
            if any(f.name == name for f in out):
                raise ValueError(f"layout field {name!r} declared twice")
            if not (isinstance(size, int) and size > 0):
                raise ValueError(f"layout field {name!r}: its size must be a positive int, not {size!r}")
            out.append(Field(name, at, size))
            at += size
        self.fields: tuple[Field, ...] = tuple(out)
        self.size: int = at

    @property
    def offsets(self) -> tuple[int, ...]:
        """The fields' offsets, in declaration order."""
        return tuple(f.offset for f in self.fields)

    def __getitem__(self, name: str) -> Field:
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(name)

    def __repr__(self) -> str:
        return f"Layout({', '.join(f'{f.name}@{f.offset}+{f.size}' for f in self.fields)}; size {self.size})"


# The scratch space of both filters: a measurement (H, R, y, z) for the gated update of update.py, its
# intermediate products, and the predictions' working rows. The measurement's four fields come first and in
# this order: ``_clear_measurement`` zeroes them as one run, from W_H to the end of W_Z.
WORK_LAYOUT = Layout(
    ("W_H", 18),  # H (3x6)
    ("W_R", 9),  # R (3x3)
    ("W_Y", 3),  # y, the innovation
    ("W_Z", 3),  # z, the measurement
    ("W_PHT", 18),  # P H^T (6x3)
    ("W_S", 9),  # S (3x3)
    ("W_SINV", 9),  # S^-1 (3x3)
    ("W_K", 18),  # K (6x3)
    ("W_DX", 6),  # dx = K y
    ("W_A", 36),  # I - K H (6x6)
    ("W_M", 36),  # (I - K H) P (6x6)
    ("W_KR", 18),  # K R (6x3)
    ("W_ROT", 9),  # the navigation's R_zyx (3x3)
    ("W_TOP", 18),  # the top rows of Phi P (the AHRS) or F P (the navigation) (3x6)
)
(W_H, W_R, W_Y, W_Z, W_PHT, W_S, W_SINV, W_K, W_DX, W_A, W_M, W_KR, W_ROT,
 W_TOP) = WORK_LAYOUT.offsets
WORK = WORK_LAYOUT.size
