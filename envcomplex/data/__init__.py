"""Datasets: the sample store every model trains on, and the readers that fill it."""

from envcomplex.data.samples import (
    DYNAMICS_COLUMNS,
    Sample,
    SampleStore,
    SampleStoreError,
    SampleWriter,
    StoreSpec,
)

__all__ = [
    "DYNAMICS_COLUMNS",
    "Sample",
    "SampleStore",
    "SampleStoreError",
    "SampleWriter",
    "StoreSpec",
]
