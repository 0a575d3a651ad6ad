"""Parallel execution: the same bytes for 1 or 2 workers and on a Dask cluster."""

from __future__ import annotations

import hashlib
import json
import re
import shutil
from pathlib import Path

import pytest

from mocapik.parallel import Execution, ExecutionError, map_ordered
from mocapik.pipeline.cache import dataset_hash
from mocapik.pipeline.runner import run_pipeline

TABLES = ("table2_rms.csv", "table3_end_posture.csv", "anova.csv", "trial_errors.csv",
          "visual_weights.csv", "quarantine.csv")  # fmt: skip


NANNY_ENV = {"OMP_NUM_THREADS": 1, "MKL_NUM_THREADS": 1, "OPENBLAS_NUM_THREADS": 1}


def _worker_env() -> str | None:
    import os

    return os.environ.get("MALLOC_TRIM_THRESHOLD_")


def _square(chunk: list[int]) -> list[int]:
    return [x * x for x in chunk]


@pytest.fixture(scope="module")
def dataset(small_realistic: Path) -> Path:
    return small_realistic


def _digests(out: Path) -> dict[str, str]:
    return {n: hashlib.sha256((out / "tables" / n).read_bytes()).hexdigest() for n in TABLES}


def _fails_on_three(chunk: list[int]) -> list[int]:
    if 3 in chunk:
        raise ValueError("three")
    return chunk


def _dies(_: object) -> None:
    import os

    os._exit(3)


def test_every_executor_gives_the_results_in_task_order() -> None:
    parts = [[k, k + 1] for k in range(0, 23, 2)]
    seen: list[tuple[int, int]] = []
    done = map_ordered(_square, parts, Execution(workers=2),
                       lambda done, total: seen.append((done, total)))  # fmt: skip
    assert done == [_square(p) for p in parts]
    assert seen == [(k, len(parts)) for k in range(1, len(parts) + 1)]
    assert map_ordered(_square, parts, Execution(workers=1)) == [_square(p) for p in parts]
    for workers in (1, 2):
        with pytest.raises(ValueError, match="three"):
            map_ordered(_fails_on_three, [[1], [2], [3], [4]], Execution(workers=workers))
    with pytest.raises(ExecutionError, match="ended abruptly"):
        map_ordered(_dies, [1, 2, 3], Execution(workers=2))
    for bad in (0, True):
        with pytest.raises(ExecutionError):
            Execution(workers=bad)


def test_one_and_two_workers_give_identical_tables(dataset: Path, small_reference: Path,
                                                   tmp_path: Path) -> None:  # fmt: skip
    # Two workers run the subjects' tasks and draw the figures in worker processes: the same
    # bytes as the serial run (the shared reference, made on one process).
    shutil.copytree(small_reference, tmp_path / "w1")
    run_pipeline(dataset, tmp_path / "w2", execution=Execution(workers=2))
    assert _digests(tmp_path / "w1") == _digests(tmp_path / "w2")
    for rel in ("report.html", "data/joint_angles.parquet", "data/simulated.parquet"):
        assert (tmp_path / "w1" / rel).read_bytes() == (tmp_path / "w2" / rel).read_bytes(), rel
    # The same digests, of inputs and of every output.
    prov = [json.loads((tmp_path / w / "provenance.json").read_text()) for w in ("w1", "w2")]
    for key in ("input_hash", "input_files", "outputs", "stage_keys"):
        assert prov[0][key] == prov[1][key], key
    assert prov[0]["input_hash"] == dataset_hash(dataset)[0]
    assert len(prov[0]["input_files"]) > 4  # the metadata files and every raw file
    assert prov[1]["stages_run"] == prov[0]["stages_run"]
    # Reconstruction on its own, from a cached ingest (one task per subject reading its
    # cleaned trials back), gives the bytes of the fused ingest-and-reconstruct tasks, up to
    # the models' errors (the statistics and the report read only those).
    run_pipeline(dataset, tmp_path / "w3", until="ingest", execution=Execution(workers=2))
    again = run_pipeline(dataset, tmp_path / "w3", until="evaluate",
                         execution=Execution(workers=2))  # fmt: skip
    assert again.stages_cached == ["ingest"] and "reconstruct" in again.stages_run
    for name in ("trial_errors.csv", "visual_weights.csv", "quarantine.csv"):
        w1, w3 = (tmp_path / w / "tables" / name for w in ("w1", "w3"))
        assert w3.read_bytes() == w1.read_bytes(), name
    for rel in ("data/joint_angles.parquet", "data/simulated.parquet"):
        assert (tmp_path / "w1" / rel).read_bytes() == (tmp_path / "w3" / rel).read_bytes(), rel


def test_a_run_can_stop_after_ingest(dataset: Path, tmp_path: Path) -> None:
    for workers in (1, 2):
        result = run_pipeline(dataset, tmp_path / f"w{workers}", until="ingest",
                              execution=Execution(workers=workers))  # fmt: skip
        assert result.stages_run == ["ingest"] and result.report is None
        prov = json.loads((tmp_path / f"w{workers}" / "provenance.json").read_text())
        assert sorted(prov["outputs"]) == ["tables/calibration.csv", "tables/quarantine.csv",
                                          "tables/repairs.csv", "tables/trial_notes.csv"]
        assert prov["input_hash"] == dataset_hash(dataset)[0]


def test_dask_local_cluster_gives_identical_tables(dataset: Path, tmp_path: Path) -> None:
    import dask
    from distributed import LocalCluster

    # The nanny's MALLOC_TRIM_THRESHOLD_ slows numpy work in the workers; the whole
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
    said = re.escape("cannot reach the Dask scheduler at tcp://127.0.0.1:9: connection refused")
    with pytest.raises(ExecutionError, match=said):
        map_ordered(_square, [[1], [2]], Execution(scheduler="tcp://127.0.0.1:9"))
