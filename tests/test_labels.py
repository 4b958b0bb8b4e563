"""Tests of envcomplex.data.labels: reading, validation errors, and the template command."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from envcomplex.data.labels import (
    LabelError,
    read_labels,
    segment_windows,
    write_template,
)
from envcomplex.data.synthetic import write_video
from envcomplex.labels.cli import main

HEADER = "video,start_s,end_s,complexity,driving\n"


def _csv(tmp_path: Path, body: str, header: str = HEADER) -> Path:
    path = tmp_path / "labels.csv"
    path.write_text(header + body)
    return path


def test_read_labels(tmp_path: Path) -> None:
    path = _csv(tmp_path, "a,0,4,1,1\na,4,8,,\n\nb,0,4,4,0\na,8,12,0,1\n")
    rows = read_labels(path, videos={"a", "b"})
    assert [(r.video, r.start_s, r.complexity, r.driving, r.line) for r in rows] == [
        ("a", 0.0, 1, 1, 2),
        ("a", 4.0, None, None, 3),
        ("b", 0.0, 4, 0, 5),
        ("a", 8.0, 0, 1, 6),
    ]


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ("a,0,4,5,1\n", r":2: complexity 5 outside 0..4"),
        ("a,0,4,-1,1\n", r":2: complexity -1 outside"),
        ("a,0,4,high,1\n", r":2: complexity 'high' is not an integer"),
        ("a,0,4,1,2\n", r":2: driving 2 outside 0..1"),
        ("a,0,4,1,\n", r":2: driving \(0 or 1\) is required"),
        ("a,0,4,1,1\na,x,8,1,1\n", r":3: start_s 'x' is not a number"),
        ("a,0,4,1,1\na,8,8,1,1\n", r":3: end_s 8 is not after start_s 8"),
        ("a,-4,0,1,1\n", r":2: start_s '-4' must be a finite number >= 0"),
        ("a,0,4,1,1\nb,0,4,1,1\na,0,4,2,1\n", r":4: duplicates line 2"),
        ("a,0,4,1,1\na,6,10,1,1\na,2,6,1,1\n", r":4: a 2..6 s overlaps line 2"),
        ("z,0,4,1,1\n", r":2: unknown video 'z'"),
        ("a,0,4,1\n", r":2: expected 5 fields"),
        (",0,4,1,1\n", r":2: video is empty"),
    ],
)
def test_bad_rows_are_named_by_line(tmp_path: Path, body: str, message: str) -> None:
    with pytest.raises(LabelError, match=message) as caught:
        read_labels(_csv(tmp_path, body), videos={"a", "b"})
    assert "labels.csv" in str(caught.value)


def test_bad_header(tmp_path: Path) -> None:
    with pytest.raises(LabelError, match=r":1: header.*unknown column\(s\) \['score'\]"):
        read_labels(_csv(tmp_path, "a,0,4,1,1\n", "video,start_s,end_s,score,driving\n"))


def test_segment_windows_allow_a_frame_short() -> None:
    assert len(segment_windows(39.97)) == 10 and len(segment_windows(40.04)) == 10
    assert segment_windows(20.0) == [
        (0.0, 4.0),
        (4.0, 8.0),
        (8.0, 12.0),
        (12.0, 16.0),
        (16.0, 20.0),
    ]
    assert segment_windows(3.0) == []


def test_template_lists_every_segment_and_reads_back(tmp_path: Path) -> None:
    root = tmp_path / "bdd"
    write_video(root / "videos" / "train" / "v1.mov", 8.5, 10.0, (64, 36))
    write_video(root / "videos" / "100k" / "val" / "v2.mov", 4.0, 10.0, (64, 36))
    (root / "videos" / "train" / "broken.mov").write_bytes(b"\x00" * 100)
    out = tmp_path / "out" / "labels.csv"
    n_videos, n_rows, unreadable = write_template(root, out)
    assert (n_videos, n_rows) == (2, 3) and unreadable[0].startswith("broken:")
    assert out.read_text().splitlines() == [
        HEADER.strip(),
        "v1,0,4,,",
        "v1,4,8,,",
        "v2,0,4,,",
    ]
    rows = read_labels(out, videos={"v1", "v2", "broken"})
    assert all(r.complexity is None for r in rows)
    assert main(["check", "--labels", str(out), "--bdd-root", str(root)]) == 0


def test_cli_help_and_template(tmp_path: Path) -> None:
    root = tmp_path / "bdd"
    write_video(root / "videos" / "train" / "v1.mov", 4.2, 10.0, (64, 36))
    out = tmp_path / "t.csv"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "envcomplex.labels",
            "template",
            "--bdd-root",
            str(root),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        cwd=Path(__file__).resolve().parents[1],
    )
    assert run.returncode == 0, run.stderr
    assert f"wrote {out}" in run.stdout and out.read_text().count("\n") == 2
    helped = subprocess.run(
        [sys.executable, "-m", "envcomplex.labels", "template", "--help"],
        capture_output=True,
        text=True,
        cwd=Path(__file__).resolve().parents[1],
    )
    assert "--bdd-root" in helped.stdout and "--segment-s" in helped.stdout


def test_check_reports_the_bad_line(tmp_path: Path, capsys) -> None:
    path = _csv(tmp_path, "a,0,4,1,1\na,4,8,7,1\n")
    assert main(["check", "--labels", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and "labels.csv:3: complexity 7 outside 0..4" in err
    assert main(["check", "--labels", str(tmp_path / "missing.csv")]) == 2
    assert "missing.csv" in capsys.readouterr().err
    path = _csv(tmp_path, "a,0,4,1,1\na,4,8,,\nb,0,4,3,0\n")
    assert main(["check", "--labels", str(path)]) == 0
    assert "3 segments of 2 videos, 1 unlabelled; complexity 1: 1, 3: 1" in capsys.readouterr().out


def test_a_template_of_a_plain_folder_and_a_check_against_it(tmp_path: Path, capsys) -> None:
    write_video(tmp_path / "mine" / "day1" / "drive.mp4", 8.3, 10.0, (64, 36))
    write_video(tmp_path / "mine" / "park.mov", 4.1, 10.0, (64, 36))
    out = tmp_path / "labels.csv"
    assert main(["template", "--videos", str(tmp_path / "mine"), "--out", str(out)]) == 0
    assert out.read_text().splitlines()[1:] == ["drive,0,4,,", "drive,4,8,,", "park,0,4,,"]
    assert main(["check", "--labels", str(out), "--videos", str(tmp_path / "mine")]) == 0
    (tmp_path / "other.csv").write_text(HEADER + "elsewhere,0,4,1,1\n")
    capsys.readouterr()
    assert main(["check", "--labels", str(tmp_path / "other.csv"), "--videos",
                 str(tmp_path / "mine")]) == 2  # fmt: skip
    assert "unknown video 'elsewhere'" in capsys.readouterr().err
