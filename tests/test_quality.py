"""ruff and mypy (strict) are part of the tests: the public API stays typed and lint-clean."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(args, cwd=ROOT, capture_output=True, text=True, check=False)


def test_ruff_clean() -> None:
    if shutil.which("ruff") is None:
        pytest.fail("ruff is missing: install the test extra, pip install '.[test]'")
    done = _run("ruff", "check", "src", "tests", "bench", "docs")
    assert done.returncode == 0, done.stdout + done.stderr


def test_mypy_clean() -> None:
    done = _run(sys.executable, "-m", "mypy", "src/mocapik")
    assert done.returncode == 0, done.stdout + done.stderr
