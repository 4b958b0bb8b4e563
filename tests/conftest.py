"""Shared fixtures: where the real data of ``../shared/data`` is; one torch thread."""

from __future__ import annotations

import subprocess
from pathlib import Path

import pytest

_DATA_ROOTS = (
    Path(__file__).resolve().parents[1].parent / "shared" / "data",
    Path("/work/shared/data"),
)
_CANDIDATES = tuple(root / "bdd100k-info" for root in _DATA_ROOTS)


def find_shared_data(name: str, pattern: str = "*") -> Path | None:
    """The folder ``name`` of the shared real data (beside the checkout, then /work/shared)
    holding files matching ``pattern``, or None."""
    for root in _DATA_ROOTS:
        folder = root / name
        if folder.is_dir() and any(folder.glob(pattern)):
            return folder
    return None


def find_bdd_info_dir() -> Path | None:
    """The folder of real BDD100K info files: beside the checkout, then /work/shared."""
    return find_shared_data("bdd100k-info", "*.json")


def _shared_or_skip(name: str, pattern: str) -> Path:
    folder = find_shared_data(name, pattern)
    if folder is None:
        roots = ", ".join(str(r / name) for r in _DATA_ROOTS)
        pytest.skip(f"shared data {name}/ not found; looked in {roots}")
    return folder


@pytest.fixture(scope="session")
def real_dashcam_dir() -> Path:
    """The two real Udacity dashcam clips (960x540 and 1280x720, 25 fps, with audio)."""
    return _shared_or_skip("real-dashcam", "*.mp4")


@pytest.fixture(scope="session")
def yolov3_tiny_dir() -> Path:
    """The original Darknet YOLOv3-tiny (COCO): yolov3-tiny.cfg, .weights, coco.names."""
    return _shared_or_skip("yolov3-tiny", "*.weights")


@pytest.fixture(scope="session")
def bdd_info_dir() -> Path:
    folder = find_bdd_info_dir()
    if folder is None:
        pytest.skip(
            "real BDD100K info files not found; looked in " + ", ".join(str(c) for c in _CANDIDATES)
        )
    return folder


@pytest.fixture
def one_thread():
    """Tiny tensors run fastest, and steadiest on a shared machine, on one thread."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="session")
def ffmpeg() -> str:
    """The ffmpeg binary of the imageio-ffmpeg wheel (a test dependency)."""
    imageio_ffmpeg = pytest.importorskip("imageio_ffmpeg")
    return imageio_ffmpeg.get_ffmpeg_exe()


def _ffmpeg(exe: str, *args: str) -> None:
    subprocess.run([exe, "-hide_banner", "-loglevel", "error", "-y", *args], check=True)


@pytest.fixture(scope="session")
def video_variants(tmp_path_factory, ffmpeg: str, real_dashcam_dir: Path) -> dict[str, Path]:
    """Real-world video files made from the real clips: a ``.mov``, 29.97 and 30 fps,
    rotation metadata, a 2.5 s clip, a file truncated after its header, a broken file."""
    d = tmp_path_factory.mktemp("variants")
    white = str(real_dashcam_dir / "udacity-solidWhiteRight.mp4")  # 960x540, 8.84 s
    project = str(real_dashcam_dir / "udacity-project-video-8s.mp4")  # 1280x720, 8 s
    x264 = ["-c:v", "libx264", "-preset", "ultrafast", "-c:a", "copy"]
    _ffmpeg(ffmpeg, "-i", white, "-t", "5", "-c", "copy", str(d / "clip.mov"))
    _ffmpeg(ffmpeg, "-i", white, "-t", "5", "-r", "30000/1001", "-vf", "scale=640:360", *x264, str(d / "ntsc.mp4"))  # fmt: skip
    _ffmpeg(ffmpeg, "-i", project, "-r", "30", "-vf", "scale=640:360", *x264, str(d / "thirty.mp4"))  # fmt: skip
    _ffmpeg(ffmpeg, "-display_rotation", "90", "-i", white, "-t", "5", "-c", "copy", str(d / "rotated.mp4"))  # fmt: skip
    _ffmpeg(ffmpeg, "-i", white, "-t", "2.5", "-c", "copy", str(d / "short.mp4"))
    _ffmpeg(ffmpeg, "-i", project, "-vf", "scale=640:360", *x264, "-movflags", "+faststart", str(d / "whole.mp4"))  # fmt: skip
    data = (d / "whole.mp4").read_bytes()
    (d / "truncated.mp4").write_bytes(data[: int(len(data) * 0.6)])  # the header still says 8 s
    (d / "broken.mp4").write_text("not a video\n")
    return {p.stem: p for p in d.iterdir()}
