"""What a run writes: the stages' output files, tables/quarantine.csv and provenance.json.

Every file is written atomically and provenance.json last, with the sha256 of every other
output: a rerun whose provenance matches (:func:`outputs_current`) has nothing to do.
"""

from __future__ import annotations

import hashlib
import json
import platform
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mocapik import __version__
from mocapik.atomic import file_sha256, write_bytes_atomic, write_file_atomic, write_text_atomic
from mocapik.csv_bytes import csv_bytes, write_csv
from mocapik.pipeline.record import Getter, Output, Stage

if TYPE_CHECKING:
    import pandas as pd

    from mocapik.pipeline.runner import RunInputs


def problems(stages: list[Stage], get: Getter) -> list[Any]:
    """Every trial or file the stages set aside."""
    return [p for s in stages for p in s.problems(get)]


def quarantine(problems: list[Any]) -> pd.DataFrame:
    """tables/quarantine.csv of these problems."""
    from mocapik.ingest.problems import quarantine_frame

    return quarantine_frame(problems)


def write_quarantine(out: Path, found: list[Any]) -> None:
    """tables/quarantine.csv alone (a run that stops still says what it set aside)."""
    write_bytes_atomic(out / "tables/quarantine.csv", csv_bytes(quarantine(found)))


def set_aside_summary(found: list[Any], listed: int | None, most: int = 3) -> str:
    """How many trials were set aside, and the most common reasons (numbers folded)."""
    import re
    from collections import Counter

    trials = {(p.subject_id, p.trial_id): p for p in found if p.trial_id}
    kinds = Counter(re.sub(r"\d+(\.\d+)?", "#", p.message) for p in trials.values())
    examples = {re.sub(r"\d+(\.\d+)?", "#", p.message): p.message for p in trials.values()}
    of = f" of {listed} listed" if listed else ""
    lines = [f"{len(trials)} trial(s){of} were set aside; the most common reasons:"]
    lines += [f"  {n} x {examples[kind]}" for kind, n in kinds.most_common(most)]
    lines.append("  (every one, with its file, in tables/quarantine.csv)")
    return "\n".join(lines)


def counts(stages: list[Stage], get: Getter) -> dict[str, Any]:
    """The stages' counts, merged (provenance.json's ``counts``)."""
    merged: dict[str, Any] = {}
    for s in stages:
        merged.update(s.counts(get))
    return merged


def provenance(inp: RunInputs, file_hashes: dict[str, str], counts: dict[str, Any],
                seconds: dict[str, float]) -> dict[str, Any]:  # fmt: skip
    """provenance.json's content: inputs, parameters, keys, counts, seconds, versions."""
    import numba
    import numpy
    import pandas as pd
    import scipy
    import statsmodels

    return {
        "dataset": inp.name, "dataset_path": str(inp.dataset.resolve()),
        "input_hash": inp.input_hash, "input_files": file_hashes,
        "parameters": inp.config, "stage_keys": inp.keys, "counts": counts, "seconds": seconds,
        "random_seeds": "none: every stage is deterministic (the synthetic generator's seed is "
                        "in the dataset's truth/generator.toml)",
        "versions": {"mocapik": __version__, "python": platform.python_version(),
                     "numpy": numpy.__version__, "scipy": scipy.__version__,
                     "pandas": pd.__version__, "numba": numba.__version__,
                     "statsmodels": statsmodels.__version__},
    }  # fmt: skip


def outputs_current(out: Path, run_key: str) -> bool:
    """Whether ``out`` holds this run's outputs, each file as provenance.json recorded it."""
    prov = out / "provenance.json"
    if not prov.is_file():
        return False
    try:
        doc = json.loads(prov.read_text("utf-8"))
    except (OSError, ValueError):
        return False
    if doc.get("run_key") != run_key:
        return False
    for rel, digest in doc.get("outputs", {}).items():
        path = out / rel
        if not path.is_file() or file_sha256(path) != digest:  # streamed: outputs are large
            return False
    return True


def _write_output(path: Path, content: Output) -> str:
    """Write one output file atomically; its sha256."""
    from mocapik.pipeline.datafiles import write_parquet  # pyarrow: only when writing

    if isinstance(content, bytes):
        write_bytes_atomic(path, content)
        return hashlib.sha256(content).hexdigest()
    if hasattr(content, "to_csv"):  # a table, written a few thousand rows at a time
        return write_file_atomic(path, lambda tmp: write_csv(content, tmp))
    return write_parquet(path, content)


def write_outputs(inp: RunInputs, wanted: list[Stage], get: Getter,
                  run: dict[str, Any]) -> dict[str, Any]:  # fmt: skip
    """Every output file of the stages in ``wanted``, then provenance.json; the counts.

    ``run``: what the run did (stages run and cached, seconds), for provenance.json.
    """
    files: dict[str, Output] = {"tables/quarantine.csv": quarantine(problems(wanted, get))}
    for stage in wanted:
        files.update(stage.outputs(get))
    hashes = {rel: _write_output(inp.out / rel, content) for rel, content in files.items()}
    figures = counts(wanted, get)
    prov = provenance(inp, inp.file_hashes, figures, run["seconds"])
    prov.update(run_key=inp.run_key, stages_run=run["stages_run"],
                stages_cached=run["stages_cached"], outputs=dict(sorted(hashes.items())))
    write_text_atomic(inp.out / "provenance.json",
                      json.dumps(prov, indent=2, sort_keys=True) + "\n")  # fmt: skip
    return figures
