"""``mocapik power``: can a planned design tell the models apart (docs/power.md)?

For each truth (the coordinated model, the non-coordinated one, and a movement neither made),
each number of subjects and each seed, a synthetic study of the design is generated and run
through the whole pipeline and verdict. Each seed's outcome is kept in
``OUT/seeds/<truth>-s<subjects>-r<repetitions>-n<noise>-<key>/seed<k>.json`` (``key``: the code
and parameters), so a larger number of seeds, or another number of subjects, reuses every one
already run. What comes out:

- ``OUT/power_verdicts.csv``: per truth and number of subjects, the share of seeds giving each
  verdict (the confusion table; the diagonal is the probability of naming the truth);
- ``OUT/power_joints.csv``: per truth, subjects, table (2: RMS, 3: end posture) and joint, the
  share of seeds in which the coordinated model comes out significantly better, or worse, by
  the paper's per-joint rule;
- ``OUT/power.png``: the probability of naming the truth against the number of subjects.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from mocapik.atomic import write_bytes_atomic
from mocapik.csv_bytes import csv_bytes
from mocapik.errors import MocapikError
from mocapik.parallel import Execution, map_ordered
from mocapik.synth.options import TRUTHS
from mocapik.verdict import VERDICTS

EXPECTED = {"coordinated": "coordinated", "noncoordinated": "noncoordinated",
            "joint-space": "neither"}  # the verdict that names each truth  # fmt: skip
Progress = Callable[[int, int], None]


class PowerError(MocapikError):
    """The power analysis cannot run as asked."""


@dataclass(frozen=True)
class Design:
    """The study being planned.

    Attributes:
        subjects: the numbers of subjects to try (each a separate set of studies).
        repetitions: repetitions of each of the 28 targets.
        noise_scale: the tracker noise, a multiple of ``mocapik synth``'s default.
        variability_scale: the weights' and alpha's spread, a multiple of its default.
        seeds: studies per truth and number of subjects.
        truths: the truths generated.
    """

    subjects: tuple[int, ...] = (10,)
    repetitions: int = 3
    noise_scale: float = 1.0
    seeds: int = 20
    truths: tuple[str, ...] = TRUTHS
    variability_scale: float = 1.0

    def __post_init__(self) -> None:
        if not self.subjects or min(self.subjects) < 2:
            raise PowerError("--subjects: every number of subjects must be at least 2 (the "
                             "verdict compares over subjects)")  # fmt: skip
        if self.repetitions < 1 or self.seeds < 1:
            raise PowerError("--repetitions and --seeds must be at least 1")
        unknown = [t for t in self.truths if t not in TRUTHS]
        if unknown or not self.truths:
            raise PowerError(f"--truth: expected some of {', '.join(TRUTHS)}, got "
                             f"{', '.join(unknown) or 'none'}")  # fmt: skip
        for name, value in (("noise", self.noise_scale), ("variability", self.variability_scale)):
            if not (np.isfinite(value) and value >= 0.0):
                raise PowerError(f"the {name} scale must be a number >= 0, got {value}")


@dataclass(frozen=True)
class Study:
    """One synthetic study: a truth, a number of subjects and a seed (a picklable task)."""

    truth: str
    subjects: int
    repetitions: int
    noise_scale: float
    seed: int
    path: str  # where its outcome is kept
    variability_scale: float = 1.0


def studies(design: Design, out: Path) -> list[Study]:
    """Every study of ``design``, the seeds of each truth interleaved (as they are run)."""
    key = _key(design)
    rows = []
    for n in design.subjects:
        for seed in range(design.seeds):
            for truth in design.truths:
                folder = (f"{truth}-s{n}-r{design.repetitions}-n{design.noise_scale:g}"
                          f"{_variability(design.variability_scale)}-{key}")
                rows.append(Study(truth, n, design.repetitions, design.noise_scale, seed,
                                  str(out / "seeds" / folder / f"seed{seed}.json"),
                                  design.variability_scale))
    return rows


def _variability(scale: float) -> str:
    return "" if scale == 1.0 else f"-v{scale:g}"


def _key(design: Design) -> str:
    """The code and the parameters every outcome depends on (not the seeds' number)."""
    from mocapik.pipeline.cache import code_hash
    from mocapik.pipeline.config import load_config

    text = json.dumps({"code": code_hash(), "config": load_config(validate=False)},
                      sort_keys=True, default=str)  # fmt: skip
    return hashlib.sha256(text.encode()).hexdigest()[:12]


def run_study(study: Study) -> dict[str, Any]:
    """One study's outcome, from its file if it was run before (then nothing is computed)."""
    path = Path(study.path)
    kept = _kept_outcome(path)
    if kept is not None:
        return kept
    from mocapik.pipeline.runner import run_pipeline
    from mocapik.synth import SynthOptions, generate, write_dataset
    from mocapik.synth.builtin import BUILTIN_OPTIONS

    options = SynthOptions(seed=study.seed, truth=study.truth,  # type: ignore[arg-type]
                           subjects=study.subjects, repetitions=study.repetitions,
                           geometry=BUILTIN_OPTIONS.geometry, static=BUILTIN_OPTIONS.static,
                           noise_scale=study.noise_scale,
                           variability_scale=study.variability_scale)  # fmt: skip
    with tempfile.TemporaryDirectory(prefix="mocapik-power-") as tmp:
        root = Path(tmp)
        write_dataset(generate(options), root / "ds")
        run_pipeline(root / "ds", root / "out", until="verdict")
        tables = root / "out" / "tables"
        verdict = pd.read_csv(tables / "verdict.csv").iloc[0]
        marks = {t: _marks(pd.read_csv(tables / f"{name}.csv"))
                 for t, name in (("2", "table2_rms"), ("3", "table3_end_posture"))}  # fmt: skip
    outcome = {**dataclasses.asdict(study), "verdict": str(verdict["verdict"]),
               "reason": str(verdict["reason"]), "p_models": _float(verdict.get("p_models")),
               "coordinated_path_ratio": _float(verdict.get("coordinated_path_ratio")),
               "noncoordinated_path_ratio": _float(verdict.get("noncoordinated_path_ratio")),
               "table2": marks["2"], "table3": marks["3"]}  # fmt: skip
    del outcome["path"]
    write_bytes_atomic(path, (json.dumps(outcome, indent=1, sort_keys=True) + "\n").encode())
    return outcome


def _kept_outcome(path: Path) -> dict[str, Any] | None:
    """A study's outcome from an earlier run; None when there is none, or it is damaged."""
    try:
        return dict(json.loads(path.read_text(encoding="utf-8")))
    except (OSError, ValueError, TypeError):  # missing or damaged: the study runs again
        return None


def _marks(table: pd.DataFrame) -> dict[str, dict[str, Any]]:
    """Per joint of Table 2 or 3: the paper's mark, p and both models' means [deg]."""
    return {str(r.joint): {"mark": r.significance if isinstance(r.significance, str) else "",
                           "p": _float(r.p_coordination),
                           "coordinated_deg": _float(r.coordinated_mean_deg),
                           "noncoordinated_deg": _float(r.noncoordinated_mean_deg)}
            for r in table.itertuples(index=False)}  # fmt: skip


def _float(value: Any) -> float | None:
    try:
        out = float(value)
    except (TypeError, ValueError):
        return None
    return out if np.isfinite(out) else None


def power(design: Design, out: Path, execution: Execution | None = None,
          progress: Progress | None = None) -> dict[str, pd.DataFrame]:  # fmt: skip
    """Run (or reuse) every study of ``design``; write and return the tables (module doc)."""
    tasks = studies(design, Path(out))
    outcomes = map_ordered(run_study, tasks, execution or Execution(), progress)
    seeds = pd.DataFrame([{k: v for k, v in o.items() if k not in ("table2", "table3")}
                          for o in outcomes])  # fmt: skip
    tables = {"power_verdicts.csv": verdict_table(seeds),
              "power_joints.csv": joint_table(outcomes),
              "power_seeds.csv": seeds}  # fmt: skip
    for name, table in tables.items():
        write_bytes_atomic(Path(out) / name, csv_bytes(table))
    write_bytes_atomic(Path(out) / "power.png", power_figure(tables["power_verdicts.csv"]))
    return tables


def verdict_table(seeds: pd.DataFrame) -> pd.DataFrame:
    """Per truth and number of subjects: the share of seeds giving each verdict."""
    rows = []
    for (truth, n), group in seeds.groupby(["truth", "subjects"], sort=False):
        counts = group["verdict"].value_counts()
        row: dict[str, Any] = {"truth": truth, "subjects": int(n), "seeds": len(group),
                               "expected_verdict": EXPECTED[str(truth)]}  # fmt: skip
        for v in VERDICTS:
            row[f"p_{v}"] = float(counts.get(v, 0)) / len(group)
        row["p_right"] = row[f"p_{EXPECTED[str(truth)]}"]
        rows.append(row)
    return pd.DataFrame(rows)


def joint_table(outcomes: Sequence[dict[str, Any]]) -> pd.DataFrame:
    """Per truth, subjects, table and joint: the share of seeds with each per-joint mark."""
    rows = []
    for o in outcomes:
        for table in ("2", "3"):
            for joint, marks in o[f"table{table}"].items():
                rows.append({"truth": o["truth"], "subjects": o["subjects"], "table": table,
                             "joint": joint, "better": marks["mark"] == "improvement",
                             "worse": marks["mark"] == "worsening"})  # fmt: skip
    frame = pd.DataFrame(rows)
    if not len(frame):
        return frame
    out = (frame.groupby(["truth", "subjects", "table", "joint"], sort=False)
           .agg(seeds=("better", "size"), p_coordinated_better=("better", "mean"),
                p_coordinated_worse=("worse", "mean")).reset_index())  # fmt: skip
    return out


def power_figure(verdicts: pd.DataFrame) -> bytes:
    """The probability of naming each truth against the number of subjects (PNG)."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.0, 4.0), dpi=100)
    for truth, group in verdicts.groupby("truth", sort=False):
        group = group.sort_values("subjects")
        ax.plot(group["subjects"], group["p_right"], marker="o",
                label=f"{truth} truth: verdict {EXPECTED[str(truth)]}")  # fmt: skip
    ax.set_xlabel("subjects")
    ax.set_ylabel("probability of the right verdict")
    ax.set_ylim(-0.02, 1.02)
    ax.axhline(0.8, color="0.7", lw=0.8, ls="--")
    ax.legend(fontsize=8, loc="lower right")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    plt.close(fig)
    return buf.getvalue()


@dataclass(frozen=True)
class Pilot:
    """What a pilot dataset says of the design (``--like``).

    Attributes:
        subjects, repetitions: the pilot's own (subjects reconstructed; the largest repetition).
        residual_mm, reference_residual_mm: the median reconstruction residual per sample [mm]
            of the pilot and of a ``mocapik synth`` study at the default noise.
        noise_scale: their ratio, the tracker noise the studies are given (at most
            :data:`MAX_SCALE`); the residual also holds what the linkage cannot fit, so this is
            an upper bound on the pilot's tracker noise.
        spread, reference_spread: the median over joints of the cross-validated RMS error of
            the peak-speed regression (log units, tables/visual_weights.csv), the pilot's and
            the synthetic study's; NaN when the pilot has no targets (no regression).
        variability_scale: their ratio (1 without), the subjects' and trials' spread of the
            weights the studies are given (at most :data:`MAX_SCALE`): an approximation, since
            the regression's error also holds the speeds' other sources of spread.
    """

    subjects: int
    repetitions: int
    residual_mm: float
    reference_residual_mm: float
    noise_scale: float
    spread: float = float("nan")
    reference_spread: float = float("nan")
    variability_scale: float = 1.0


MAX_SCALE = 10.0


def like(pilot: Path, out: Path) -> Pilot:
    """The pilot's design, noise and spread; its run cached under ``OUT/pilot``."""
    from mocapik.synth import SynthOptions, generate, write_dataset
    from mocapik.synth.builtin import BUILTIN_OPTIONS

    spread = _run_for_figures(Path(pilot), Path(out) / "pilot")
    trials = pd.read_csv(Path(out) / "pilot" / "data" / "trials.csv")
    reference = Path(out) / "reference"
    if not (reference / "tables" / "visual_weights.csv").is_file():
        options = SynthOptions(seed=0, subjects=4, repetitions=1,
                               geometry=BUILTIN_OPTIONS.geometry,
                               static=BUILTIN_OPTIONS.static)  # fmt: skip
        write_dataset(generate(options), reference / "ds")
    ref_spread = _run_for_figures(reference / "ds", reference)
    residual, ref = _median_residual(Path(out) / "pilot"), _median_residual(reference)
    variability = round(min(MAX_SCALE, spread / ref_spread), 2) if np.isfinite(spread) else 1.0
    return Pilot(subjects=int(trials["subject_id"].nunique()),
                 repetitions=int(np.nanmax(trials["repetition"])), residual_mm=residual,
                 reference_residual_mm=ref,
                 noise_scale=round(min(MAX_SCALE, residual / ref), 2), spread=spread,
                 reference_spread=ref_spread, variability_scale=variability)  # fmt: skip


def _run_for_figures(dataset: Path, out: Path) -> float:
    """Run ``dataset`` to its weights (or, without targets, its joint angles); the spread."""
    from mocapik.pipeline.runner import run_pipeline

    try:
        run_pipeline(dataset, out, until="weights")
    except MocapikError:  # no target, no regression: the joint angles are what it gives
        run_pipeline(dataset, out, until="reconstruct")
        return float("nan")
    table = pd.read_csv(out / "tables" / "visual_weights.csv")
    return float(table.groupby("joint")["cv_rmse_log"].first().median())


def _median_residual(run_out: Path) -> float:
    import pyarrow.parquet as pq

    column = pq.read_table(run_out / "data" / "joint_angles.parquet",
                           columns=["residual_rms_mm"]).column(0).to_numpy()  # fmt: skip
    return float(np.median(column))
