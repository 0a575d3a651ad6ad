"""Parallel execution: the same bytes for 1 or 2 workers and on a Dask cluster (issues 7, 8)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pytest

from mocapik.parallel import Execution, ExecutionError, chunked, map_ordered
from mocapik.pipeline.cache import dataset_hash
from mocapik.pipeline.runner import run_pipeline
from mocapik.synth import SynthOptions, generate, write_dataset

TABLES = ("table2_rms.csv", "table3_end_posture.csv", "anova.csv", "trial_errors.csv",
          "visual_weights.csv", "quarantine.csv")  # fmt: skip


NANNY_ENV = {"OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1, "OPENBLAS_NUM_THREADS": 1}


def _worker_env() -> str | None:
    import os

    return os.environ.get("MALLOC_TRIM_THRESHOLD_")


def _square(chunk: list[int]) -> list[int]:
    return [x * x for x in chunk]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("par") / "ds"
    write_dataset(generate(SynthOptions(subjects=3, repetitions=1, seed=21,
                                        artifacts="realistic")), out)  # fmt: skip
    return out


def _digests(out: Path) -> dict[str, str]:
    return {n: hashlib.sha256((out / "tables" / n).read_bytes()).hexdigest() for n in TABLES}


def test_chunks_cover_everything_in_order() -> None:
    items = list(range(23))
    parts = chunked(items, 5)
    assert [x for p in parts for x in p] == items and len(parts) == 5
    assert chunked(items, 100) == [[x] for x in items]
    assert map_ordered(_square, parts, Execution(workers=2)) == [_square(p) for p in parts]
    with pytest.raises(ExecutionError):
        Execution(workers=0)


def _negate(x: int) -> int:
    return -x


def _boom(x: int) -> int:
    if x == 9:
        raise ValueError("no third")
    return x


def test_chained_tasks_come_back_in_order_and_errors_are_raised() -> None:
    from mocapik.parallel import map_chained

    items = list(range(7))
    firsts_seen: list[tuple[int, int]] = []
    seconds_seen: list[int] = []
    firsts, seconds = map_chained(
        _square, [[x] for x in items], lambda k, r: None if k % 3 == 0 else r[0], _negate, 2,
        (lambda done, total: firsts_seen.append((done, total)), seconds_seen.append))
    assert firsts == [[x * x] for x in items]
    assert seconds == {k: -k * k for k in items if k % 3}  # none for items 0, 3 and 6
    assert firsts_seen == [(k, 7) for k in range(1, 8)]
    assert sorted(seconds_seen) == list(range(1, 5))
    with pytest.raises(ValueError, match="no third"):
        map_chained(_square, [[x] for x in items], lambda k, r: r[0], _boom, 2)


_PREPARED: list[str] = []  # set by a prepare() in this process; seen by forked workers


def _write_marker(path: str) -> str:
    import os

    Path(path).write_text(str(os.getpid()))
    return path


def _prepared(_: object) -> list[str]:
    return list(_PREPARED)


def _dies(_: object) -> None:
    import os

    os._exit(3)


def test_chained_first_tasks_run_beside_prepare_and_second_tasks_inherit_it(
    tmp_path: Path,
) -> None:
    import os
    import time

    from mocapik.parallel import map_chained

    marker = tmp_path / "first-task-ran"
    seen_during_prepare: list[bool] = []

    def prepare() -> None:  # waits (up to 20 s) for a first task started before it
        deadline = time.monotonic() + 20
        while not marker.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        seen_during_prepare.append(marker.exists())
        _PREPARED.append("compiled")

    try:
        firsts, seconds = map_chained(_write_marker, [str(marker)] + [str(tmp_path / f"m{k}")
                                                                       for k in range(5)],
                                      lambda k, r: k, _prepared, 2, prepare=prepare)  # fmt: skip
    finally:
        _PREPARED.clear()
    assert seen_during_prepare == [True]  # the early worker did not wait for prepare()
    assert int(marker.read_text()) != os.getpid()
    assert seconds == {k: ["compiled"] for k in range(6)}  # forked after prepare()
    assert firsts[0] == str(marker) and len(firsts) == 6
    with pytest.raises(ExecutionError, match="ended abruptly"):
        map_chained(_dies, [1, 2, 3], lambda k, r: None, _prepared, 2)


def test_one_and_two_workers_give_identical_tables(
    dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # Two workers also read the raw files ahead in a forked helper, write the Parquet files in
    # threads and draw the figures early, in a forked worker and this process: the same bytes
    # as the serial run.
    import tempfile

    scratch = tmp_path / "scratch"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    run_pipeline(dataset, tmp_path / "w1", execution=Execution(workers=1))
    run_pipeline(dataset, tmp_path / "w2", execution=Execution(workers=2))
    assert "read ahead: " in (tmp_path / "w2" / "run.log").read_text()
    assert "read ahead" not in (tmp_path / "w1" / "run.log").read_text()
    assert list(scratch.iterdir()) == []  # the read-ahead folder is gone
    assert _digests(tmp_path / "w1") == _digests(tmp_path / "w2")
    for rel in ("report.html", "data/joint_angles.parquet", "data/simulated.parquet"):
        assert (tmp_path / "w1" / rel).read_bytes() == (tmp_path / "w2" / rel).read_bytes(), rel
    # Two workers hash the dataset in a forked process and encode the tables before the
    # report stage: the same digests, of inputs and of every output.
    prov = [json.loads((tmp_path / w / "provenance.json").read_text()) for w in ("w1", "w2")]
    for key in ("input_hash", "input_files", "outputs", "stage_keys"):
        assert prov[0][key] == prov[1][key], key
    assert prov[0]["input_hash"] == dataset_hash(dataset)[0]
    assert len(prov[0]["input_files"]) > 4  # the metadata files and every raw file
    # With two workers ingest and reconstruct share their workers: both are still timed apart.
    assert prov[1]["stages_run"] == prov[0]["stages_run"]
    assert all(prov[1]["seconds"][s] > 0 for s in ("ingest", "reconstruct"))


def test_the_shared_pool_is_timed_as_two_stages(
    dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import time

    from mocapik.pipeline import chain

    real = chain.run_ingest_and_reconstruct

    def timed(*args, **kwargs):  # type: ignore[no-untyped-def]
        ing, rec, _ = real(*args, **kwargs)
        time.sleep(0.3)
        return ing, rec, 0.25  # reconstruction alone: the last 0.25 s of the pool's time

    monkeypatch.setattr(chain, "run_ingest_and_reconstruct", timed)
    result = run_pipeline(dataset, tmp_path / "w2", until="reconstruct",
                          execution=Execution(workers=2))  # fmt: skip
    assert result.stages_run == ["ingest", "reconstruct"]
    assert 0.25 <= result.seconds["reconstruct"] < 0.25 + 1.0
    assert result.seconds["ingest"] >= 0.05


def test_a_run_can_stop_after_ingest(dataset: Path, tmp_path: Path) -> None:
    for workers in (1, 2):
        result = run_pipeline(dataset, tmp_path / f"w{workers}", until="ingest",
                              execution=Execution(workers=workers))  # fmt: skip
        assert result.stages_run == ["ingest"] and result.report is None
        prov = json.loads((tmp_path / f"w{workers}" / "provenance.json").read_text())
        assert sorted(prov["outputs"]) == ["tables/quarantine.csv"]
        assert prov["input_hash"] == dataset_hash(dataset)[0]


def test_dask_local_cluster_gives_identical_tables(dataset: Path, tmp_path: Path) -> None:
    import dask
    from distributed import LocalCluster

    # TRAPS.md: the nanny's MALLOC_TRIM_THRESHOLD_ slows numpy work in the workers; the whole
    # table must be replaced (a None entry is not enough), keeping the single-thread BLAS.
    with dask.config.set({"distributed.nanny.pre-spawn-environ": NANNY_ENV}):
        with LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1",
                          dashboard_address=None, processes=True) as cluster:  # fmt: skip
            from distributed import Client

            with Client(cluster) as client:
                assert set(client.run(_worker_env).values()) == {None}
            run_pipeline(dataset, tmp_path / "dask", until="statistics",
                         execution=Execution(scheduler=cluster.scheduler_address))  # fmt: skip
    run_pipeline(dataset, tmp_path / "local", until="statistics", execution=Execution(workers=1))
    assert _digests(tmp_path / "dask") == _digests(tmp_path / "local")


def test_unreachable_scheduler_is_a_clear_error(dataset: Path, tmp_path: Path) -> None:
    with pytest.raises(ExecutionError, match="cannot reach the Dask scheduler"):
        map_ordered(_square, [[1], [2]], Execution(scheduler="tcp://127.0.0.1:9"))
