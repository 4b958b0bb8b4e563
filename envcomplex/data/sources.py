"""Where a dataset's videos are, and each one's dynamics: a BDD100K root or any folder.

- A BDD100K root (:func:`envcomplex.data.bdd.find_videos`): ``videos/<split>/`` with the
  info files of ``info/<split>/``.
- Any folder of ``.mp4``/``.mov`` files, searched recursively (:func:`find_folder_videos`);
  the split is the folder the video sits in, relative to the root (``""`` at the top).

A video is named by its file stem, the name ``labels serve --videos`` and ``merge`` give it;
two videos of one name are an error. Its dynamics come, in this order, from its BDD100K info
file (under ``info/`` or ``<stem>.json`` beside it), from a generic ``<stem>.dynamics.csv``
beside it (:mod:`envcomplex.data.tracks`), or from nowhere (``dynamics_path`` None).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from envcomplex.data.bdd import VIDEO_SUFFIXES, BDDFormatError, find_videos
from envcomplex.data.tracks import dynamics_beside


@dataclass(frozen=True)
class VideoSource:
    """One video and the file its dynamics come from (None: it has none)."""

    name: str
    split: str
    video_path: Path
    dynamics_path: Path | None


def find_folder_videos(root: str | os.PathLike[str]) -> list[tuple[str, Path]]:
    """``(name, path)`` of every ``.mp4``/``.mov`` under ``root`` (recursively), by path.

    Raises:
        ValueError: ``root`` is not a folder, or two videos share a name (both named).
    """
    root = Path(root)
    if not root.is_dir():
        raise ValueError(f"{root}: not a folder")
    found: dict[str, Path] = {}
    for path in sorted(root.rglob("*")):
        if path.suffix.lower() in VIDEO_SUFFIXES and path.is_file():
            if path.stem in found:
                raise ValueError(f"{path}: video name {path.stem!r} also at {found[path.stem]}")
            found[path.stem] = path
    return sorted(found.items(), key=lambda item: item[1])


def find_sources(
    *, bdd_root: str | os.PathLike[str] | None = None, videos: str | os.PathLike[str] | None = None
) -> list[VideoSource]:
    """Every video of a BDD100K root or of a plain folder, sorted by name, with the file its
    dynamics come from.

    Raises:
        ValueError: neither or both roots given, a root that is no folder (or no BDD100K
            tree), or a name that two videos share.
    """
    if (bdd_root is None) == (videos is None):
        raise ValueError("give one of a BDD100K root and a folder of videos")
    if bdd_root is not None:
        try:
            bdd = find_videos(bdd_root)
        except BDDFormatError as e:
            raise ValueError(str(e)) from None
        return [
            VideoSource(v.name, v.split, v.video_path, v.info_path or dynamics_beside(v.video_path))
            for v in bdd
        ]
    root = Path(videos)
    sources = []
    for name, path in find_folder_videos(root):
        folder = path.parent.relative_to(root).as_posix()
        sources.append(
            VideoSource(name, "" if folder == "." else folder, path, dynamics_beside(path))
        )
    return sorted(sources, key=lambda s: s.name)


__all__ = ["VideoSource", "find_folder_videos", "find_sources"]
