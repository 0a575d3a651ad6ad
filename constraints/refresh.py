"""Write constraints/test.txt: the versions of everything `pip install '.[test]'` installed here.

The README's test line installs with `-c constraints/test.txt`, so a fresh machine gets the
checkers (mypy, ruff) and what their verdict depends on (numpy's stubs, ...) at the versions
the tests last passed with. Refresh on purpose: upgrade, run the tests, then
`python constraints/refresh.py` and commit the file.
"""

import importlib.metadata as md
import re
from pathlib import Path

from packaging.requirements import Requirement

ROOTS = (("mocapik", ("test", "dask")),)


def _key(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def closure() -> dict[str, str]:
    """Every installed distribution the roots require, transitively, with its version."""
    seen: dict[str, str] = {}

    def walk(name: str, extras: tuple[str, ...] = ()) -> None:
        try:
            dist = md.distribution(name)
        except md.PackageNotFoundError:
            return
        if _key(name) in seen and not extras:
            return
        seen[_key(name)] = dist.version
        for text in dist.requires or []:
            req = Requirement(text)
            if req.marker and not any(req.marker.evaluate({"extra": e}) for e in extras or ("",)):
                continue
            walk(req.name, tuple(req.extras))

    for name, extras in ROOTS:
        walk(name, extras)
    seen.pop("mocapik", None)
    return seen


if __name__ == "__main__":
    pins = closure()
    out = Path(__file__).with_name("test.txt")
    out.write_text("# Written by constraints/refresh.py; see its docstring.\n"
                   + "".join(f"{k}=={v}\n" for k, v in sorted(pins.items())))
    print(f"{out}: {len(pins)} pins")
