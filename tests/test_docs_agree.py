"""The pages that say what ``make train`` runs say what the Makefile runs, and it runs on the machine's cores."""

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = ["README.md", "docs/getting_started.rst", "docs/zoo.rst", "docs/index.rst"]


def _train_command() -> str:
    recipe = (ROOT / "Makefile").read_text().split("\ntrain:")[1].split("\n")[1].strip()
    return recipe.replace("$(PY)", "python").replace(" $(ARGS)", "")


@pytest.mark.parametrize("page", PAGES)
def test_the_page_states_what_make_train_runs(page):
    command = _train_command()
    assert command.startswith("python -m sb3_gaxnet.train ") and "--conf-file" in command
    assert command in (ROOT / page).read_text(), f"{page} does not state `{command}`"


def test_make_train_uses_the_cores_and_the_tests_one_thread(tmp_path):
    """The one-thread exports apply to the test targets only (they once applied to every target, make train too)."""
    python = tmp_path / "python"
    python.write_text('#!/bin/sh\necho "threads=$OMP_NUM_THREADS $*"\n')
    python.chmod(0o755)
    (tmp_path / "stamp").touch()  # the installed venv, newer than pyproject.toml and constraints.txt
    env = {key: value for key, value in os.environ.items() if not key.endswith("_NUM_THREADS")}
    run = subprocess.run(
        ["make", "-s", "train", "test", f"PY={python}", f"STAMP={tmp_path / 'stamp'}"],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    train, test = run.stdout.splitlines()
    assert train == f"threads= {_train_command().removeprefix('python ')}"
    assert test.startswith("threads=1 -m pytest")
