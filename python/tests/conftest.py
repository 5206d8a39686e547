"""Shared fixtures: the repository, the CLI binary, and one campaign run both
ways (the CLI into a folder, the Python package in memory)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest

import fitcoupling

ROOT = Path(__file__).resolve().parents[2]


def cli_binary() -> Path:
    """The `fitcoupling` binary of this checkout (FITCOUPLING_BIN, else target/debug)."""
    b = Path(os.environ.get("FITCOUPLING_BIN", ROOT / "target" / "debug" / "fitcoupling"))
    if not b.exists():
        pytest.fail(f"{b}: no fitcoupling binary; run `cargo build --locked` first or set FITCOUPLING_BIN")
    return b


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(cli_binary()), *args], check=True, capture_output=True, text=True)


class Both:
    """A campaign copied into a fresh folder, run by the CLI into `cli_out`
    and by `fitcoupling.run` as `py`."""

    def __init__(self, source: Path, tmp: Path, **options):
        self.dir = tmp / source.name
        shutil.copytree(source, self.dir)
        self.tracks = self.dir / "tracks.csv"
        self.cli_out = tmp / f"{source.name}.cli"
        run_cli(str(self.tracks), "--out-dir", str(self.cli_out), "--quiet", "--poses")
        self.py = fitcoupling.run(self.tracks, **options)

    def cli_json(self, name: str) -> dict:
        return json.loads((self.cli_out / name).read_text())


@pytest.fixture(scope="session")
def hover(tmp_path_factory) -> Both:
    return Both(ROOT / "fixtures" / "hover_a", tmp_path_factory.mktemp("hover"))


@pytest.fixture(scope="session")
def beam_riding(tmp_path_factory) -> Both:
    return Both(ROOT / "fixtures" / "beam_riding", tmp_path_factory.mktemp("beam"))


@pytest.fixture(scope="session")
def unseen(tmp_path_factory) -> Both:
    """A campaign the repository does not ship: 8 synthetic hover flights, seed 7."""
    tmp = tmp_path_factory.mktemp("unseen")
    src = tmp / "made" / "unseen"
    run_cli("synth", str(ROOT / "fixtures" / "truth_hover.json"), "--flights", "8", "--seed", "7",
            "--out-dir", str(src))
    return Both(src, tmp)
