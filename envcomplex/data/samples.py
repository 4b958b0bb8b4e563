"""The sample store: heat maps, dynamics and labels of 4-second clips, in shards.

A store is a folder::

    STORE/manifest.json           shapes, rates, each shard's name, labels, groups and
                                  where each sample's dynamics came from
    STORE/<shard>/heatmaps.npy    (n, K, H, W) float32, K keyframes (12)
    STORE/<shard>/dynamics.npy    (n, T, 4) float32 [a_x m/s², v m/s, a_y m/s², yaw_rate rad/s]
    STORE/<shard>/labels.npy      (n,) int64, complexity 0..n_classes-1
    STORE/<shard>/index.json      the group (source video) and metadata of each sample

The arrays are plain ``.npy`` files, memory-mapped on read, so a store larger than memory
trains without loading it whole. A shard is written under a temporary name and renamed into
place, then the manifest is replaced atomically: a crash leaves either the old store or the
new one, never a shard that loads half-written. Shards a crash left out of the manifest are
ignored (and overwritten on the next write). Writers usually make one shard per source
video, which makes long jobs resumable (:meth:`SampleWriter.has_shard`).

Each sample records where its dynamics came from (``meta["dynamics_source"]``, listed in
the manifest): ``"info"`` (a BDD100K info file), ``"csv"`` (a generic dynamics CSV),
another word a writer chose (``"simulator"``, ``"synthetic"``), or :data:`NO_DYNAMICS`
(``"none"``: the video had none, and the stored rows are zeros). Stores written before
sources were recorded read as ``"given"``. Readers that train put a stand-in in place of the
missing rows (:meth:`SampleStore.batch`'s ``fallback``): the training mean, the same
stand-in ``predict`` gives a video without dynamics.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from envcomplex.io import atomic_directory, atomic_write_json

FORMAT = "envcomplex-samples"
VERSION = 1
DYNAMICS_COLUMNS = ("a_x", "v", "a_y", "yaw_rate")  # m/s², m/s, m/s², rad/s
NO_DYNAMICS = "none"  # the dynamics source of a sample whose video had none
UNRECORDED_SOURCE = "given"  # a sample of a store written before sources were recorded
_SHARD_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*$")


class SampleStoreError(ValueError):
    """A store, shard or sample is missing, damaged or inconsistent (the message names it)."""


@dataclass(frozen=True)
class Sample:
    """One 4-second clip.

    Attributes:
        heatmaps: ``(K, H, W)`` float32 heat maps of the K keyframes (12 x 72 x 128).
        dynamics: ``(T, 4)`` float32 ``[a_x, v, a_y, yaw_rate]`` at the store's rate.
        label: complexity level, ``0..n_classes-1``.
        group: the source video, so that no fold splits one video.
        meta: anything else (``video``, ``start_s``, ``detector``, ...), JSON-serialisable.
    """

    heatmaps: np.ndarray
    dynamics: np.ndarray
    label: int
    group: str
    meta: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class StoreSpec:
    """Shapes and rates every sample of a store shares."""

    heatmap_shape: tuple[int, int, int] = (12, 72, 128)  # (keyframes, H, W)
    dynamics_shape: tuple[int, int] = (40, 4)  # (T, 4): 4 s at 10 Hz
    dynamics_rate_hz: float = 10.0
    n_classes: int = 5

    def __post_init__(self) -> None:
        if len(self.heatmap_shape) != 3 or min(self.heatmap_shape) < 1:
            raise ValueError(f"heatmap_shape must be (K, H, W) > 0, got {self.heatmap_shape}")
        if len(self.dynamics_shape) != 2 or self.dynamics_shape[1] != len(DYNAMICS_COLUMNS):
            raise ValueError(f"dynamics_shape must be (T, 4), got {self.dynamics_shape}")
        if self.dynamics_shape[0] < 1 or self.dynamics_rate_hz <= 0:
            raise ValueError(
                f"dynamics need T >= 1 and a positive rate, got {self.dynamics_shape} at "
                f"{self.dynamics_rate_hz} Hz"
            )
        if self.n_classes < 2:
            raise ValueError(f"n_classes must be >= 2, got {self.n_classes}")

    def to_json(self) -> dict[str, Any]:
        return {
            "heatmap_shape": list(self.heatmap_shape),
            "dynamics_shape": list(self.dynamics_shape),
            "dynamics_rate_hz": self.dynamics_rate_hz,
            "dynamics_columns": list(DYNAMICS_COLUMNS),
            "n_classes": self.n_classes,
        }

    @classmethod
    def from_json(cls, data: dict[str, Any], where: str) -> StoreSpec:
        try:
            return cls(
                heatmap_shape=tuple(int(v) for v in data["heatmap_shape"]),
                dynamics_shape=tuple(int(v) for v in data["dynamics_shape"]),
                dynamics_rate_hz=float(data["dynamics_rate_hz"]),
                n_classes=int(data["n_classes"]),
            )
        except (KeyError, TypeError, ValueError) as e:
            raise SampleStoreError(f"{where}: bad or missing store spec field: {e}") from None


def _read_manifest(root: Path) -> dict[str, Any]:
    path = root / "manifest.json"
    if not path.is_file():
        raise SampleStoreError(f"{root} is not a sample store: {path} is missing")
    try:
        manifest = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise SampleStoreError(f"{path} is damaged: {e}") from None
    if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
        raise SampleStoreError(f"{path} is not an {FORMAT} manifest")
    if manifest.get("version") != VERSION:
        raise SampleStoreError(
            f"{path}: store version {manifest.get('version')!r}, this code reads {VERSION}"
        )
    if not isinstance(manifest.get("shards"), list):
        raise SampleStoreError(f"{path}: field 'shards' is missing or not a list")
    return manifest


class _Shard:
    """The memory-mapped arrays of one shard, checked against the manifest when opened."""

    def __init__(self, root: Path, entry: dict[str, Any], spec: StoreSpec) -> None:
        self.name = entry["name"]
        folder = root / self.name
        arrays = {}
        expect = {
            "heatmaps": ((entry["count"], *spec.heatmap_shape), np.float32),
            "dynamics": ((entry["count"], *spec.dynamics_shape), np.float32),
            "labels": ((entry["count"],), np.int64),
        }
        for key, (shape, dtype) in expect.items():
            path = folder / f"{key}.npy"
            if not path.is_file():
                raise SampleStoreError(f"shard {self.name!r}: {path} is missing")
            try:
                array = np.load(path, mmap_mode="r", allow_pickle=False)
            except (OSError, ValueError) as e:
                raise SampleStoreError(f"shard {self.name!r}: {path} is damaged: {e}") from None
            if array.shape != shape or array.dtype != dtype:
                raise SampleStoreError(
                    f"shard {self.name!r}: {path} holds {array.dtype}{list(array.shape)}, "
                    f"the manifest expects {np.dtype(dtype)}{list(shape)}"
                )
            arrays[key] = array
        index_path = folder / "index.json"
        try:
            index = json.loads(index_path.read_text())
            meta = index["meta"]
        except (OSError, ValueError, KeyError, TypeError) as e:
            raise SampleStoreError(f"shard {self.name!r}: {index_path} is damaged: {e}") from None
        if len(meta) != entry["count"]:
            raise SampleStoreError(
                f"shard {self.name!r}: {index_path} has {len(meta)} entries, expected "
                f"{entry['count']}"
            )
        self.heatmaps = arrays["heatmaps"]
        self.dynamics = arrays["dynamics"]
        self.labels = arrays["labels"]
        self.meta: list[dict[str, Any]] = meta


class SampleStore(Sequence[Sample]):
    """Read a sample store; ``store[i]`` is a :class:`Sample`, loaded lazily.

    ``labels`` and ``groups`` come from the manifest, so folds can be planned without
    touching the heat maps. A damaged or missing shard raises :class:`SampleStoreError`
    naming it when first read; :meth:`verify` opens every shard at once.

    Example:
        >>> import tempfile
        >>> tmp = tempfile.TemporaryDirectory()  # the store is made inside it
        >>> clip = Sample(np.zeros((12, 72, 128)), np.zeros((40, 4)), 1, group="video-0001")
        >>> SampleWriter(f"{tmp.name}/store").write_shard("video-0001", [clip])
        1
        >>> store = SampleStore(f"{tmp.name}/store")
        >>> s = store[0]; s.heatmaps.shape, s.dynamics.shape, s.label
        ((12, 72, 128), (40, 4), 1)
        >>> tmp.cleanup()
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        self.root = Path(path)
        manifest = _read_manifest(self.root)
        where = str(self.root / "manifest.json")
        self.spec = StoreSpec.from_json(manifest, where)
        self.attrs: dict[str, Any] = dict(manifest.get("attrs", {}))
        self._entries: list[dict[str, Any]] = []
        labels, groups, sources = [], [], []
        for k, entry in enumerate(manifest["shards"]):
            try:
                name, count = str(entry["name"]), int(entry["count"])
                shard_labels = [int(v) for v in entry["labels"]]
                shard_groups = [str(v) for v in entry["groups"]]
                shard_sources = [
                    str(v) for v in entry.get("dynamics_sources", [UNRECORDED_SOURCE] * count)
                ]
            except (KeyError, TypeError, ValueError) as e:
                raise SampleStoreError(f"{where}: shard entry {k} is malformed: {e}") from None
            if {len(shard_labels), len(shard_groups), len(shard_sources)} != {count}:
                raise SampleStoreError(f"{where}: shard {name!r} lists a wrong number of samples")
            self._entries.append({"name": name, "count": count})
            labels += shard_labels
            groups += shard_groups
            sources += shard_sources
        self.labels = np.asarray(labels, dtype=np.int64)
        self.groups = np.asarray(groups, dtype=object)
        self.dynamics_sources = np.asarray(sources, dtype=object)
        self.has_dynamics = self.dynamics_sources != NO_DYNAMICS
        counts = [e["count"] for e in self._entries]
        self._starts = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self._open: dict[int, _Shard] = {}

    def __len__(self) -> int:
        return int(self._starts[-1])

    @property
    def shard_names(self) -> list[str]:
        return [e["name"] for e in self._entries]

    def _locate(self, index: int) -> tuple[_Shard, int, int]:
        if not isinstance(index, (int, np.integer)) or isinstance(index, bool):
            raise TypeError(f"store index must be an int, got {type(index).__name__}")
        n = len(self)
        i = int(index) + n if index < 0 else int(index)
        if not 0 <= i < n:
            raise IndexError(f"sample {index} out of range for a store of {n}")
        k = int(np.searchsorted(self._starts, i, side="right") - 1)
        return self._shard(k), i - int(self._starts[k]), i

    def _shard(self, k: int) -> _Shard:
        if k not in self._open:
            self._open[k] = _Shard(self.root, self._entries[k], self.spec)
        return self._open[k]

    def __getitem__(self, index: int) -> Sample:  # type: ignore[override]
        shard, j, i = self._locate(index)
        return Sample(
            heatmaps=np.array(shard.heatmaps[j]),
            dynamics=np.array(shard.dynamics[j]),
            label=int(shard.labels[j]),
            group=str(self.groups[i]),
            meta=dict(shard.meta[j]),
        )

    def dynamics_counts(self, indices: Iterable[int] | None = None) -> dict[str, int]:
        """How many of the samples ``indices`` (all by default) have each dynamics source."""
        idx = np.arange(len(self)) if indices is None else self._as_indices(indices)
        names, counts = np.unique(self.dynamics_sources[idx].astype(str), return_counts=True)
        return {str(n): int(c) for n, c in zip(names, counts)}

    def describe_dynamics(self, indices: Iterable[int] | None = None) -> str:
        """``"38 of 40 samples have real dynamics (info 30, csv 8); 2 get the fallback"``."""
        counts = self.dynamics_counts(indices)
        missing = counts.pop(NO_DYNAMICS, 0)
        real = sum(counts.values())
        kinds = ", ".join(f"{k} {n}" for k, n in sorted(counts.items()))
        return (
            f"{real} of {real + missing} samples have real dynamics"
            + (f" ({kinds})" if kinds else "")
            + f"; {missing} without get the fallback (the training mean)"
        )

    def batch(
        self, indices: Iterable[int], fallback: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Heat maps ``(B, K, H, W)``, dynamics ``(B, T, 4)`` and labels ``(B,)`` at once.

        Reads each shard touched with one fancy-indexed copy (in sorted order, which is
        what memory-mapped files read fastest), however the indices are ordered. With
        ``fallback`` (``(4,)`` or ``(T, 4)``), samples without dynamics get it instead of
        their zeros.
        """
        idx = self._as_indices(indices)
        heat = np.empty((len(idx), *self.spec.heatmap_shape), dtype=np.float32)
        dyn = np.empty((len(idx), *self.spec.dynamics_shape), dtype=np.float32)
        shard_of = np.searchsorted(self._starts, idx, side="right") - 1
        for k in np.unique(shard_of):
            rows = np.flatnonzero(shard_of == k)
            rows = rows[np.argsort(idx[rows], kind="stable")]
            local = idx[rows] - self._starts[k]
            shard = self._shard(int(k))
            heat[rows] = shard.heatmaps[local]
            dyn[rows] = shard.dynamics[local]
        if fallback is not None:
            dyn[~self.has_dynamics[idx]] = np.asarray(fallback, np.float32)
        return heat, dyn, self.labels[idx]

    def _as_indices(self, indices: Iterable[int]) -> np.ndarray:
        """Sample indices as an int64 array in ``0..len-1`` (negative ones count from the end)."""
        idx = np.asarray(list(indices) if not isinstance(indices, np.ndarray) else indices)
        if idx.size == 0:
            return np.zeros(0, dtype=np.int64)
        if idx.ndim != 1 or not np.issubdtype(idx.dtype, np.integer) or idx.dtype == bool:
            raise TypeError(f"store indices must be a 1-D sequence of ints, got {idx.dtype}")
        n = len(self)
        bad = (idx < -n) | (idx >= n)
        if bad.any():
            raise IndexError(f"sample {idx[bad][0]} out of range for a store of {n}")
        return np.where(idx < 0, idx + n, idx).astype(np.int64)

    def meta(self, index: int) -> dict[str, Any]:
        shard, j, _ = self._locate(index)
        return dict(shard.meta[j])

    def verify(self) -> None:
        """Open every shard now; raises :class:`SampleStoreError` naming the first bad one."""
        for k in range(len(self._entries)):
            self._shard(k)

    def __repr__(self) -> str:
        return f"SampleStore({str(self.root)!r}, samples={len(self)}, shards={len(self._entries)})"


class SampleWriter:
    """Write (or extend) a sample store, one atomic shard at a time.

    Opening an existing store resumes it: its shards are kept, and the spec must match.

    Example:
        >>> import tempfile
        >>> tmp = tempfile.TemporaryDirectory()  # the store is made inside it
        >>> samples = [Sample(np.zeros((12, 72, 128)), np.zeros((40, 4)), 2, "video-0001")]
        >>> w = SampleWriter(f"{tmp.name}/store", StoreSpec())
        >>> if not w.has_shard("video-0001"):
        ...     w.write_shard("video-0001", samples)
        1
        >>> SampleWriter(f"{tmp.name}/store").has_shard("video-0001")  # resumed: it is kept
        True
        >>> tmp.cleanup()
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        spec: StoreSpec | None = None,
        attrs: dict[str, Any] | None = None,
    ) -> None:
        self.root = Path(path)
        if (self.root / "manifest.json").exists():
            manifest = _read_manifest(self.root)
            existing = StoreSpec.from_json(manifest, str(self.root / "manifest.json"))
            if spec is not None and spec != existing:
                raise SampleStoreError(
                    f"{self.root} holds samples of spec {existing}, cannot add {spec}"
                )
            self.spec = existing
            self._manifest = manifest
            if attrs:
                self._manifest.setdefault("attrs", {}).update(attrs)
        else:
            if self.root.exists() and any(self.root.iterdir()):
                raise SampleStoreError(f"{self.root} exists, is not empty and is not a store")
            self.spec = spec or StoreSpec()
            self._manifest = {
                "format": FORMAT,
                "version": VERSION,
                **self.spec.to_json(),
                "attrs": dict(attrs or {}),
                "shards": [],
            }
            self._save()

    def _save(self) -> None:
        atomic_write_json(self.root / "manifest.json", self._manifest)

    def has_shard(self, name: str) -> bool:
        return any(e["name"] == name for e in self._manifest["shards"])

    def set_attrs(self, **attrs: Any) -> None:
        """Record store-wide facts (detector, source, command) in the manifest."""
        self._manifest.setdefault("attrs", {}).update(attrs)
        self._save()

    def _check(self, k: int, sample: Sample, name: str) -> tuple[np.ndarray, np.ndarray]:
        where = f"shard {name!r}, sample {k}"
        heat = np.asarray(sample.heatmaps, dtype=np.float32)
        dyn = np.asarray(sample.dynamics, dtype=np.float32)
        if heat.shape != self.spec.heatmap_shape:
            raise SampleStoreError(
                f"{where}: heatmaps shape {heat.shape}, store expects {self.spec.heatmap_shape}"
            )
        if dyn.shape != self.spec.dynamics_shape:
            raise SampleStoreError(
                f"{where}: dynamics shape {dyn.shape}, store expects {self.spec.dynamics_shape}"
            )
        if not (np.isfinite(heat).all() and np.isfinite(dyn).all()):
            raise SampleStoreError(f"{where}: heatmaps or dynamics hold NaN or inf")
        label = sample.label
        if isinstance(label, bool) or not isinstance(label, (int, np.integer)):
            raise SampleStoreError(f"{where}: label must be an int, got {label!r}")
        if not 0 <= int(label) < self.spec.n_classes:
            raise SampleStoreError(f"{where}: label {label} outside 0..{self.spec.n_classes - 1}")
        if not isinstance(sample.group, str) or not sample.group:
            raise SampleStoreError(f"{where}: group must be a non-empty str, got {sample.group!r}")
        try:
            json.dumps(sample.meta)
        except TypeError as e:
            raise SampleStoreError(f"{where}: meta is not JSON-serialisable: {e}") from None
        return heat, dyn

    def write_shard(self, name: str, samples: Sequence[Sample]) -> int:
        """Write ``samples`` as shard ``name`` atomically (replacing one of that name).

        Returns the number of samples written. An empty list writes nothing.
        """
        if not isinstance(name, str) or not _SHARD_NAME.match(name) or name == "manifest.json":
            raise SampleStoreError(
                f"shard name {name!r} must be letters, digits, '.', '_' or '-' and start "
                "with a letter or digit"
            )
        if not samples:
            return 0
        checked = [self._check(k, s, name) for k, s in enumerate(samples)]
        with atomic_directory(self.root / name) as tmp:
            np.save(tmp / "heatmaps.npy", np.stack([h for h, _ in checked]))
            np.save(tmp / "dynamics.npy", np.stack([d for _, d in checked]))
            np.save(tmp / "labels.npy", np.asarray([int(s.label) for s in samples], np.int64))
            (tmp / "index.json").write_text(json.dumps({"meta": [s.meta for s in samples]}))
        entry = {
            "name": name,
            "count": len(samples),
            "labels": [int(s.label) for s in samples],
            "groups": [s.group for s in samples],
            "dynamics_sources": [
                str(s.meta.get("dynamics_source", UNRECORDED_SOURCE)) for s in samples
            ],
        }
        shards = [e for e in self._manifest["shards"] if e["name"] != name]
        shards.append(entry)
        self._manifest["shards"] = shards
        self._save()
        return len(samples)


__all__ = [
    "DYNAMICS_COLUMNS",
    "NO_DYNAMICS",
    "UNRECORDED_SOURCE",
    "Sample",
    "SampleStore",
    "SampleStoreError",
    "SampleWriter",
    "StoreSpec",
]
