"""The chunk planner: how the runs of a sweep are cut into chunks.

A sweep's runs form an N-D array over the gain axes then the initial-condition axes (or the
``run`` axis).  A chunk is one block of that array and, at the same time, exactly one chunk of
every Zarr array of the store: so each finished chunk writes its own files, never a file that
another chunk writes too, and a chunk is re-done as a whole.  The block shape is
``(1, ..., 1, c_j, S_{j+1}, ..., S_{N-1})``: full along the trailing axes, cut along one axis
``j`` so that a block holds at most ``chunk_runs`` runs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..errors import ParameterError


@dataclass(frozen=True)
class ChunkPlan:
    """Blocks of an N-D run array.

    Parameters
    ----------
    shape : tuple of int
        The run array's shape ``S`` (every entry >= 1).
    chunk_runs : int
        Most runs one chunk may hold, >= 1.

    Raises
    ------
    ParameterError
        If ``chunk_runs < 1`` or a dimension is empty.
    """

    shape: tuple[int, ...]
    chunk_runs: int

    def __post_init__(self) -> None:
        if isinstance(self.chunk_runs, bool) or not isinstance(self.chunk_runs, int) or self.chunk_runs < 1:
            raise ParameterError(f"chunk_runs must be an integer >= 1; got {self.chunk_runs!r}")
        if not self.shape or any(int(s) < 1 for s in self.shape):
            raise ParameterError(f"a sweep needs at least one point on every axis; got shape {self.shape}")
        object.__setattr__(self, "shape", tuple(int(s) for s in self.shape))

    @property
    def n_runs(self) -> int:
        """Runs in the whole sweep (the product of the shape)."""
        return math.prod(self.shape)

    @property
    def chunk_shape(self) -> tuple[int, ...]:
        """Shape of one block (the Zarr chunk shape of every run-shaped array)."""
        S = self.shape
        tail = 1
        j = len(S) - 1
        while j > 0 and tail * S[j] <= self.chunk_runs:
            tail *= S[j]
            j -= 1
        # now S[j+1:] (product ``tail``) fits; cut axis j
        if tail * S[j] <= self.chunk_runs:
            return S
        c = max(1, self.chunk_runs // tail)
        return (1,) * j + (c,) + S[j + 1:]

    @property
    def blocks(self) -> tuple[int, ...]:
        """Number of blocks along each axis."""
        return tuple(-(-s // c) for s, c in zip(self.shape, self.chunk_shape))

    @property
    def n_chunks(self) -> int:
        """Chunks in the whole sweep (the product of the block counts)."""
        return math.prod(self.blocks)

    def region(self, chunk: int) -> tuple[slice, ...]:
        """The slices of block ``chunk`` (C order over :attr:`blocks`).

        Raises
        ------
        ParameterError
            If ``chunk`` is not in ``[0, n_chunks)``.
        """
        if not 0 <= chunk < self.n_chunks:
            raise ParameterError(f"chunk must lie in [0, {self.n_chunks}); got {chunk}")
        idx = np.unravel_index(chunk, self.blocks)
        return tuple(
            slice(int(i) * c, min((int(i) + 1) * c, s)) for i, c, s in zip(idx, self.chunk_shape, self.shape)
        )

    def region_shape(self, chunk: int) -> tuple[int, ...]:
        """The shape of chunk ``chunk``'s region of the grid (smaller at the grid's far edges)."""
        return tuple(r.stop - r.start for r in self.region(chunk))

    def indices(self, chunk: int) -> NDArray[np.int64]:
        """Multi-indices ``(R, N)`` of the runs of block ``chunk``, in C order."""
        region = self.region(chunk)
        grids = np.indices(tuple(r.stop - r.start for r in region)).reshape(len(region), -1).T
        return grids + np.array([r.start for r in region], dtype=np.int64)
