from pathlib import Path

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


@pytest.fixture(scope="session")
def tiny_realistic(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """2 subjects x 28 targets, default noise, every artifact class (inches)."""
    from mocapik.synth import SynthOptions, generate, write_dataset

    out = tmp_path_factory.mktemp("data") / "tiny_realistic"
    write_dataset(generate(SynthOptions(subjects=2, repetitions=1, artifacts="realistic",
                                        seed=5)), out)  # fmt: skip
    return out
