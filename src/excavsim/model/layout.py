"""Named layouts of the flat float64 blocks the compiled code passes around.

Compiled kernels take their parameters, memory and outputs as flat arrays (no reference counting,
no allocation in the loop). A :class:`Layout` declares such a block once, as named fields with a
size, a unit and a description; the offsets, the packers and the column names of a recorded
block are generated from it, so code and tests address fields by name, never by a bare number.
A field of size 3 is per joint (``_boom``, ``_arm``, ``_bucket``), of size 2 per axis (``_x``,
``_y``), of size 1 a scalar; other sizes are numbered (``_0``, ``_1``, ...), unless the field
names its own suffixes (the two triangles ``("boom", "arm")``, say).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from excavsim.model.joints import JOINTS

_AXES = ("x", "y")


@dataclass(frozen=True)
class Field:
    """One named field of a block: ``size`` floats in ``unit`` (``suffixes``: their own names)."""

    name: str
    size: int
    unit: str
    description: str
    suffixes: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        if self.suffixes is not None and len(self.suffixes) != self.size:
            raise ValueError(
                f"field {self.name!r}: {len(self.suffixes)} suffixes for {self.size} floats"
            )

    def columns(self) -> list[str]:
        """The names of this field's floats: its suffixes, per joint, per axis, the name itself,
        or numbered."""
        if self.suffixes is not None:
            return [f"{self.name}_{s}" for s in self.suffixes]
        if self.size == 1:
            return [self.name]
        suffixes = JOINTS if self.size == 3 else _AXES if self.size == 2 else range(self.size)
        return [f"{self.name}_{s}" for s in suffixes]


class Layout:
    """A flat block made of named fields, in order."""

    def __init__(self, name: str, fields: tuple[Field, ...]):
        self.name = name
        self.fields = fields
        self._offset: dict[str, int] = {}
        offset = 0
        for f in fields:
            if f.name in self._offset:
                raise ValueError(f"layout {name}: field {f.name!r} declared twice")
            if f.size < 1:
                raise ValueError(f"layout {name}: field {f.name!r}: size must be >= 1")
            self._offset[f.name] = offset
            offset += f.size
        self.size = offset
        self._field = {f.name: f for f in fields}

    def offset(self, name: str) -> int:
        """Where field ``name`` starts in the block."""
        try:
            return self._offset[name]
        except KeyError:
            raise KeyError(
                f"layout {self.name}: no field {name!r}; fields: {', '.join(self._offset)}"
            ) from None

    def field(self, name: str) -> Field:
        """The declaration of field ``name``."""
        self.offset(name)  # words a missing name
        return self._field[name]

    def columns(self) -> list[str]:
        """One name per float of the block, in block order."""
        return [c for f in self.fields for c in f.columns()]

    def units(self) -> dict[str, str]:
        """The unit of every column."""
        return {c: f.unit for f in self.fields for c in f.columns()}

    def descriptions(self) -> dict[str, str]:
        """The description of every column."""
        return {c: f.description for f in self.fields for c in f.columns()}

    def names(self) -> tuple[str, ...]:
        """The field names, in block order."""
        return tuple(f.name for f in self.fields)

    def pack(
        self, values: dict[str, object], fill: float = 0.0, complete: bool = False
    ) -> np.ndarray:
        """A block with the given fields set (each a scalar or an array of the field's size).

        ``complete``: every field must be given (a packer that must not leave one at ``fill``).
        """
        if complete:
            missing = [n for n in self._offset if n not in values]
            if missing:
                raise ValueError(f"layout {self.name}: not packed: {', '.join(missing)}")
        block = np.full(self.size, fill)
        for name, value in values.items():
            start = self.offset(name)
            f = self._field[name]
            v = np.ravel(np.asarray(value, dtype=float))
            if v.size != f.size:
                raise ValueError(
                    f"layout {self.name}: field {name!r} has {f.size} floats, got {v.size}"
                )
            block[start : start + f.size] = v
        return block

    def view(self, block: np.ndarray, name: str) -> np.ndarray:
        """Field ``name`` of ``block`` (a view; along the last axis for a recorded table)."""
        start = self.offset(name)
        return block[..., start : start + self._field[name].size]
