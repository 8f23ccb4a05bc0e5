"""Gain x initial-condition sweeps at scale: chunked, stored in Zarr, resumable, on Dask.

``sweep(plant, controller, grid, initial_conditions, metrics, out=DIR, t_final=...)`` runs every
combination of the gain ``grid`` and the initial conditions through the batched simulator,
chunk by chunk, and writes each chunk's metrics to the Zarr store ``DIR`` as it finishes
(``xarray.open_zarr(DIR)``).  See ``docs/sweep.md``.
"""

from .core import DEFAULT_CHUNK_RUNS as DEFAULT_CHUNK_RUNS
from .core import SweepInterrupted as SweepInterrupted
from .core import SweepResult as SweepResult
from .core import prepare as prepare
from .core import sweep as sweep
from .execute import DaskCluster as DaskCluster
from .execute import InProcess as InProcess
from .execute import LocalDaskCluster as LocalDaskCluster
from .grid import Axis as Axis
from .grid import ICGrid as ICGrid
from .grid import ICPoints as ICPoints
from .grid import ICRandom as ICRandom
from .grid import Spacing as Spacing
from .grid import gain_axes as gain_axes
from .metrics import VERDICT_CODES as VERDICT_CODES
from .metrics import Metric as Metric
from .plan import ChunkPlan as ChunkPlan
from .store import SweepMismatchError as SweepMismatchError
