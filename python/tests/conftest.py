"""Shared fixtures: the CLI binary (LESSON_BIN, set by ctest) for cross-checks against it."""
import os
import shutil
import subprocess

import pytest


@pytest.fixture(scope="session")
def lesson_bin():
    path = os.environ.get("LESSON_BIN") or shutil.which("lesson")
    if not path:
        pytest.skip("LESSON_BIN is not set (ctest sets it to build/lesson)")
    return path


@pytest.fixture(scope="session")
def cli(lesson_bin):
    def run(*args):
        return subprocess.run([lesson_bin, *map(str, args)], check=True, capture_output=True,
                              text=True).stdout
    return run
