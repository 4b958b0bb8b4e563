"""Tests of envcomplex.parallel: the local and Ray backends give the same results, resume
and failure listing of compare_agents, evaluate and make_dataset on a local Ray."""

from __future__ import annotations

import json
import math
import sys
import time

import pytest
from test_evaluate import SMALL  # the evaluate tests' small network

import benchmarks.compare_agents as compare
from envcomplex.parallel import (
    Backend,
    Done,
    Executor,
    LocalExecutor,
    RayExecutor,
    read_folder,
    run_tasks,
    write_folder,
)

ray = pytest.importorskip("ray", reason='the Ray backend needs pip install -e ".[ray]"')

TINY = [
    "--env",
    "highway-fast-v0",
    "--seeds",
    "1",
    "--timesteps",
    "64",
    "--eval-episodes",
    "1",
    "--workers",
    "2",
]


@pytest.fixture(scope="module")
def local_ray():
    """A local Ray of 2 CPUs for the module's tests (the executor uses it as it is)."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    # this module's functions travel by value: Ray's workers cannot import tests/
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield
    ray.shutdown()


def _count_to(n: int, channel) -> int:
    for _ in range(n):
        channel.put(1)
    return n


@pytest.mark.parametrize("name", ["local", "ray"])
def test_a_task_that_raises_is_listed_while_the_others_finish(name, local_ray) -> None:
    backend = Backend(name, workers=2)
    got = {
        task: (result, error) for task, result, error in run_tasks(math.sqrt, [4, -1, 9], backend)
    }
    assert got[4] == (2.0, None) and got[9] == (3.0, None)
    assert got[-1][0] is None and "ValueError: math domain error" in got[-1][1]


@pytest.mark.parametrize("name", ["local", "ray"])
def test_progress_of_tasks_reaches_the_caller(name, local_ray) -> None:
    seen: list[int] = []
    done = run_tasks(_count_to, [3, 4], Backend(name, workers=2), progress=seen.append)
    assert sorted(result for _, result, _ in done) == [3, 4]
    assert sum(seen) == 7


def _busy_reporting(seconds: float, channel) -> tuple[float, float]:
    start = time.time()
    while time.time() - start < seconds:
        sum(range(20_000))
        channel.put(1)
    return start, time.time()


def test_ray_runs_no_more_tasks_at_once_than_their_cpus(local_ray) -> None:
    """Tasks that report progress all the time keep their CPUs: on 2 CPUs no third starts
    while two run (a task blocked in ray.get would lend its CPU to another)."""
    backend = Backend("ray", workers=2)
    done = run_tasks(_busy_reporting, [1.5] * 4, backend, progress=lambda n: None)
    spans = [result for _, result, _ in done]
    for start, _ in spans:  # the tasks running when this one started, itself included
        running = sum(1 for s, e in spans if s <= start < e - 0.2)
        assert running <= 2, spans


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"name": "spark"}, "--backend must be one of"),
        ({"workers": 0}, "--workers must be >= 1"),
        ({"ray_address": "auto"}, "--ray-address needs --backend ray"),
        ({"name": "ray", "ray_address": "10.0.0.1"}, "--ray-address must be 'auto' or"),
        ({"cpus_per_task": 0}, "^the CPUs of a task must be >= 1"),  # no command has a flag
    ],
)
def test_bad_backends(kwargs, message) -> None:
    with pytest.raises(ValueError, match=message):
        Backend(**kwargs)


@pytest.mark.parametrize(("name", "kind"), [("local", LocalExecutor), ("ray", RayExecutor)])
def test_each_backend_is_an_executor_and_yields_typed_records(name, kind, local_ray) -> None:
    """The two backends implement one interface; a finished task is a ``Done`` record."""
    backend = Backend(name, workers=2)
    assert isinstance(backend.executor(), kind) and isinstance(backend.executor(), Executor)
    (done,) = backend.executor().run(math.sqrt, [16], None)
    assert isinstance(done, Done) and (done.task, done.result, done.error) == (16, 4.0, None)


def test_folders_travel_as_files(tmp_path) -> None:
    (tmp_path / "a" / "sub").mkdir(parents=True)
    (tmp_path / "a" / "sub" / "x.bin").write_bytes(b"\x00\x01")
    (tmp_path / "a" / "y.json").write_text("{}")
    files = read_folder(tmp_path / "a")
    assert files == {"sub/x.bin": b"\x00\x01", "y.json": b"{}"}
    write_folder(tmp_path / "b", files, last="y.json")
    assert read_folder(tmp_path / "b") == files


def test_compare_agents_gives_the_same_rows_resumes_and_lists_failures(
    tmp_path, capsys, local_ray
) -> None:
    compare.main([*TINY, "--variants", "baseline", "noise", "--out", str(tmp_path / "local")])
    # oracle fails on highway-fast-v0 (it predicts no complexity): listed, the others finish
    argv = [*TINY, "--variants", "baseline", "noise", "oracle", "--backend", "ray"]
    argv += ["--workers", "2", "--out", str(tmp_path / "ray")]
    summary = compare.main(argv)
    assert summary["runs_failed"] == ["highway-fast-v0__oracle__dqn__seed0"]
    assert summary["runs_finished"] == 2
    assert "needs an environment that predicts" in (tmp_path / "ray" / "report.md").read_text()
    rows = json.loads((tmp_path / "ray" / "results.json").read_text())
    assert rows == json.loads((tmp_path / "local" / "results.json").read_text())
    runs = tmp_path / "ray" / "runs"
    for variant in ("baseline", "noise"):  # each run's trained model, as SB3 saves it
        assert (runs / f"highway-fast-v0__{variant}__dqn__seed0" / "model.zip").is_file()

    # resume: a rerun trains only the runs without a result
    (runs / "highway-fast-v0__noise__dqn__seed0" / "result.json").unlink()
    kept = runs / "highway-fast-v0__baseline__dqn__seed0" / "result.json"
    before = kept.stat().st_mtime_ns
    capsys.readouterr()
    compare.main(argv)
    assert "1 finished before, 2 to train" in capsys.readouterr().out
    assert kept.stat().st_mtime_ns == before
    assert json.loads((tmp_path / "ray" / "results.json").read_text()) == rows


def test_compare_agents_bad_value_is_one_error_line(capsys) -> None:
    assert compare.cli(["--timesteps", "-5"]) == 2
    assert capsys.readouterr().err == "error: --timesteps must be >= 1, got -5\n"
    assert compare.cli(["--backend", "ray", "--ray-address", "10.0.0.1:6379"]) == 2
    assert "--ray-address must be 'auto' or 'ray://HOST:PORT'" in capsys.readouterr().err


@pytest.mark.usefixtures("one_thread")  # --threads sets torch's threads: restored after
def test_evaluate_folds_as_ray_tasks_give_the_local_report(tmp_path, local_ray) -> None:
    from envcomplex.data import StoreSpec
    from envcomplex.data.toy import make_toy_store
    from envcomplex.evaluate import NETWORK, main

    store = make_toy_store(
        tmp_path / "store",
        12,
        6,
        spec=StoreSpec(heatmap_shape=(12, 8, 16)),
        class_shares=(0.3, 0.3, 0.2, 0.1, 0.1),
        seed=2,
    )
    small = tmp_path / "small.json"
    small.write_text(json.dumps(SMALL))
    args = ["--data", str(store.root), "--folds", "2", "--epochs", "1"]
    args += ["--model-config", str(small), "--val-fraction", "0.25"]
    # one process of one thread, and two Ray tasks of one thread: the same runs
    assert main([*args, "--out", str(tmp_path / "local"), "--threads", "1"]) == 0
    args += ["--threads", "2", "--workers", "2"]
    assert main([*args, "--out", str(tmp_path / "ray"), "--backend", "ray"]) == 0
    local, on_ray = (
        json.loads((tmp_path / d / "report.json").read_text()) for d in ("local", "ray")
    )
    assert on_ray["backend"] == "ray" and on_ray["threads"] == 1
    assert on_ray["per_fold"][NETWORK] == local["per_fold"][NETWORK]
    # a rerun on Ray resumes the same job (workers and backend are not settings)
    assert main([*args, "--out", str(tmp_path / "ray"), "--backend", "ray"]) == 0


def test_make_dataset_videos_as_ray_tasks_give_the_same_files(tmp_path, local_ray) -> None:
    from envcomplex.sim import make_dataset as md

    tiny = ["--videos", "2", "--seconds", "4", "--size", "64x36", "--no-progress"]
    assert md.main([*tiny, "--out", str(tmp_path / "local")]) == 0
    assert md.main([*tiny, "--out", str(tmp_path / "ray"), "--backend", "ray"]) == 0
    for sub in ("info/train", "boxes"):
        assert read_folder(tmp_path / "ray" / sub) == read_folder(tmp_path / "local" / sub), sub
    for name in ("labels.csv", "skipped.csv", "job.json"):
        assert (tmp_path / "ray" / name).read_bytes() == (tmp_path / "local" / name).read_bytes()
    videos = sorted((tmp_path / "ray" / "videos" / "train").glob("*.mov"))
    assert len(videos) == 2 and all(v.stat().st_size > 0 for v in videos)
