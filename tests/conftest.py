import numpy as np
import pytest

from mocapik.linkage import Linkage, build_linkage

STATURES_M = (1.52, 1.68, 1.75, 1.93)


@pytest.fixture(params=STATURES_M, ids=lambda s: f"stature{s}")
def linkage(request: pytest.FixtureRequest) -> Linkage:
    return build_linkage(stature_m=request.param)


def random_q(linkage: Linkage, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo, hi = linkage.limits_rad[:, 0], linkage.limits_rad[:, 1]
    return lo + (hi - lo) * rng.random((n, 14))
