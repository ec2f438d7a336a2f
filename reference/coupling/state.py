"""The block state of a coupled problem: named fields stacked in one vector.

``x = [x_name1, x_name2, ...]``; every field lives on the reference domain Omega_0 (the
mesh). :class:`BlockLayout` maps names to slices, splits and joins.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class BlockLayout:
    """Names and sizes of the blocks, in order."""

    names: tuple[str, ...]
    sizes: tuple[int, ...]

    def __post_init__(self):
        if len(self.names) != len(self.sizes) or len(set(self.names)) != len(self.names):
            raise ValueError(f"block names {self.names} must be unique, one size each")

    @property
    def offsets(self) -> dict[str, int]:
        return dict(zip(self.names, np.concatenate([[0], np.cumsum(self.sizes)[:-1]])))

    @property
    def size(self) -> int:
        return int(sum(self.sizes))

    def slice(self, name: str) -> slice:
        if name not in self.names:
            raise ValueError(f"unknown block {name!r}; blocks are {self.names}")
        o = int(self.offsets[name])
        return slice(o, o + self.sizes[self.names.index(name)])

    def indices(self, names: tuple[str, ...]) -> np.ndarray:
        """Global indices of the blocks ``names``, in that order."""
        return np.concatenate([np.arange(self.slice(n).start, self.slice(n).stop)
                               for n in names])

    def split(self, x: np.ndarray) -> dict[str, np.ndarray]:
        x = np.asarray(x)
        if x.shape != (self.size,):
            raise ValueError(f"state has shape {x.shape}, expected ({self.size},) "
                             f"(blocks {dict(zip(self.names, self.sizes))})")
        return {n: x[self.slice(n)] for n in self.names}

    def join(self, parts: dict[str, np.ndarray]) -> np.ndarray:
        missing = set(self.names) - set(parts)
        if missing:
            raise ValueError(f"missing blocks {sorted(missing)}")
        return np.concatenate([np.asarray(parts[n], dtype=float) for n in self.names])
