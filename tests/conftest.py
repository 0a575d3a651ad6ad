import shutil
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from mocapik.linkage import Linkage, build_linkage

STATURES_M = (1.52, 1.68, 1.75, 1.93)


def departing_linkage(stature_m: float = 1.70, seed: int = 3) -> Linkage:
    """A subject whose joint centres and head landmarks depart from the template by cm."""
    from mocapik.anthropometry import from_stature
    from mocapik.synth.population import departing_anthropometry

    return build_linkage(departing_anthropometry(from_stature(stature_m),
                                                 np.random.default_rng(seed)))  # fmt: skip


@pytest.fixture(params=[*STATURES_M, "departing"], ids=lambda s: f"stature{s}"
                if isinstance(s, float) else "departing")  # fmt: skip
def linkage(request: pytest.FixtureRequest) -> Linkage:
    if request.param == "departing":
        return departing_linkage()
    return build_linkage(stature_m=request.param)


def random_q(linkage: Linkage, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo, hi = linkage.limits_rad[:, 0], linkage.limits_rad[:, 1]
    return lo + (hi - lo) * rng.random((n, 14))


@pytest.fixture(scope="session")
def tiny_clean(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """2 subjects x 28 targets, no tracker noise, no digitising error, no artifacts (metres)."""
    from mocapik.synth import SynthOptions, generate, write_dataset

    out = tmp_path_factory.mktemp("data") / "tiny_clean"
    write_dataset(generate(SynthOptions(subjects=2, repetitions=1, noise=False,
                                        length_unit="m", seed=11)), out)  # fmt: skip
    return out


@pytest.fixture()
def copy_of(tmp_path: Path, tiny_realistic: Path) -> Path:
    """A copy of :func:`tiny_realistic` a test may change."""
    out = tmp_path / "ds"
    shutil.copytree(tiny_realistic, out)
    return out


def edit_toml(root: Path, old: str, new: str) -> None:
    """Replace ``old`` (which must be there) by ``new`` in ``root``'s dataset.toml."""
    path = root / "dataset.toml"
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))


@pytest.fixture(scope="session")
def tiny_realistic(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """2 subjects x 28 targets, default noise, every artifact class (inches)."""
    from mocapik.synth import SynthOptions, generate, write_dataset

    out = tmp_path_factory.mktemp("data") / "tiny_realistic"
    write_dataset(generate(SynthOptions(subjects=2, repetitions=1, artifacts="realistic",
                                        seed=5)), out)  # fmt: skip
    return out


@pytest.fixture(scope="session")
def small_realistic(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """3 subjects x 28 targets, default noise, every artifact class: a whole run in seconds.

    Shared, read only: a test that changes it works on a copy.
    """
    from mocapik.synth import SynthOptions, generate, write_dataset

    out = tmp_path_factory.mktemp("data") / "small_realistic"
    write_dataset(generate(SynthOptions(subjects=3, repetitions=1, seed=3,
                                        artifacts="realistic")), out)  # fmt: skip
    return out


@pytest.fixture(scope="session")
def small_reference(small_realistic: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A whole run of :func:`small_realistic` on one process, every stage computed.

    The run other runs of that dataset are compared with; read only (a test that reruns into
    it works on a copy).
    """
    from mocapik.parallel import Execution
    from mocapik.pipeline.runner import run_pipeline
    from mocapik.pipeline.stages import STAGE_NAMES

    out = tmp_path_factory.mktemp("runs") / "small_reference"
    result = run_pipeline(small_realistic, out, execution=Execution(workers=1))
    assert result.stages_run == list(STAGE_NAMES)
    return out


# The joints the data determine (not the neck/head split, nor the two joints it leaks into).
DETERMINED = ("torso_extension", "torso_lateral_bend", "torso_axial_rotation",
              "clavicle_horizontal", "clavicle_vertical", "shoulder_flexion",
              "shoulder_abduction", "upperarm_axial_rotation", "elbow_flexion",
              "neck_vertical")  # fmt: skip


def truth_errors(root: Path, params: Any = None) -> tuple[dict[str, float], float, Any, Any]:
    """A synthetic dataset ingested and reconstructed as the pipeline does (``params``:
    ReconstructParams, or the defaults; the orientation weight of the recording's birds),
    against its truth.

    Returns per joint the RMS error [deg], the head orientation's in the torso [deg], the
    ingest result and the reconstruction.
    """
    import pandas as pd

    from mocapik.ingest.load import ingest
    from mocapik.joints import JOINT_NAMES
    from mocapik.linkage import head_in_torso, rotation_angle_rad
    from mocapik.reconstruct.params import ReconstructParams
    from mocapik.reconstruct.solve import reconstruct

    ing = ingest(root)
    spec = ing.dataset.spec
    p = (params or ReconstructParams()).for_recording(markers=spec.birds_are_technical_clusters)
    rec = reconstruct(ing.trials, ing.anthropometry, spec.birds, p)
    truth = pd.read_parquet(root / "truth" / "joint_angles.parquet")
    squares, head, n = np.zeros(14), 0.0, 0
    for k, t in enumerate(ing.trials):
        tr = truth[(truth.subject_id == t.subject_id) & (truth.trial_id == t.trial_id)]
        q_true = np.stack([np.interp(t.poses.time_s, tr.time_s, tr[c]) for c in JOINT_NAMES], 1)
        q = rec.q_rad[rec.trial_start[k]:rec.trial_start[k + 1]]
        squares += np.sum((q - q_true) ** 2, axis=0)
        axes = rec.linkages[t.subject_id].joint_axis
        head += float(np.sum(rotation_angle_rad(head_in_torso(q, axes),
                                                head_in_torso(q_true, axes)) ** 2))  # fmt: skip
        n += len(q)
    rms = dict(zip(JOINT_NAMES, np.degrees(np.sqrt(squares / n)), strict=True))
    return rms, float(np.degrees(np.sqrt(head / n))), ing, rec


def quarantine_checked(root: Path) -> Any:
    """The ingest's set-aside trials of ``root`` (quarantine rows), after asserting that
    ``mocapik check`` names every one of them the same, to the letter, and nothing else: check
    names what the run would (issue 35), on every bad input a test here makes."""
    from mocapik.check import check_dataset
    from mocapik.ingest.load import ingest
    from mocapik.ingest.problems import quarantine_frame
    from mocapik.parallel import Execution

    res = ingest(root)
    q = quarantine_frame(res.problems)
    report = check_dataset(root, execution=Execution(workers=1))  # no pool: these are small
    found = {(p.file, str(p)) for p in report.problems}
    stops = {(p.file, str(p)) for p in report.problems if p.fatal}  # where the run stops
    assert bool(stops) == (not res.trials), stops  # nothing left to reconstruct, said so
    listed = q[~q.reason.str.contains("not listed in trials.csv")]
    assert set(zip(listed.file, listed.reason, strict=True)) == found - stops, (found,
                                                                                listed.reason)
    return q


def stop_checked(root: Path) -> str:
    """The message the ingest of ``root`` stops with, after asserting that ``mocapik check``
    names each of its problems (each line of it) among its own, to the letter (issue 35)."""
    from mocapik.check import check_dataset
    from mocapik.ingest.load import ingest
    from mocapik.ingest.problems import IngestError
    from mocapik.parallel import Execution

    try:
        ingest(root)
    except IngestError as exc:
        message = str(exc)
    else:
        raise AssertionError(f"{root}: the ingest did not stop")
    report = check_dataset(root, execution=Execution(workers=1))
    said = " | ".join(" ".join(str(p).split()) for p in report.problems)
    head, *problems = message.splitlines()  # "the dataset cannot be used (N problems):"
    assert head.startswith("the dataset cannot be used"), head
    for line in problems:
        assert " ".join(line.split()).removeprefix("- ") in said, (line, said)
    return message


# The modules whose tests take longest (pytest --durations) run first, each kept whole:
# pytest-xdist hands the rest out as workers free up, so no worker is left with one of them
# at the end while the other idles.
LONGEST_FIRST = ("test_held_static", "test_reconstruct", "test_reliability", "test_plug_in_gait",
                 "test_parallel", "test_pipeline", "test_ingest", "test_trackers")


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Tests of :data:`LONGEST_FIRST`'s modules first, in its order; the others as collected."""
    def rank(item: pytest.Item) -> int:
        name = item.module.__name__.rsplit(".", 1)[-1] if item.module else ""
        return LONGEST_FIRST.index(name) if name in LONGEST_FIRST else len(LONGEST_FIRST)

    items.sort(key=rank)
