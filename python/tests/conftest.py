"""Shared fixtures: the repository's paths, the `skillgraph` binary and a real `serve` on a free
port with a fresh data directory and the shipped library."""

from __future__ import annotations

import os
import shutil
import subprocess
import time
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SKILLS = ROOT / "skills"
READY_TIMEOUT_S = 120


def skillgraph_binary() -> Path:
    """``$SKILLGRAPH_BIN`` (set by CI: a missing file fails), else the newest cargo build."""
    given = os.environ.get("SKILLGRAPH_BIN")
    if given:
        path = Path(given)
        assert path.is_file(), f"SKILLGRAPH_BIN={given} does not exist"
        return path
    built = [ROOT / "target" / p / "skillgraph" for p in ("release", "debug")]
    built = [p for p in built if p.is_file()]
    if not built:
        pytest.skip("no skillgraph binary: run `cargo build` or set SKILLGRAPH_BIN")
    return max(built, key=lambda p: p.stat().st_mtime)


@pytest.fixture(scope="session")
def binary() -> Path:
    return skillgraph_binary()


@dataclass
class Server:
    base: str
    data_dir: Path
    process: subprocess.Popen[str]

    @property
    def operator_token(self) -> str:
        return (self.data_dir / "operator.token").read_text().strip()


@pytest.fixture(scope="session")
def server(binary: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Server]:
    data_dir = tmp_path_factory.mktemp("serve-data")
    library = tmp_path_factory.mktemp("library") / "skills"
    shutil.copytree(SKILLS, library, ignore=shutil.ignore_patterns("hrl"))
    env = {k: v for k, v in os.environ.items() if not k.startswith("SKILLGRAPH_")}
    env.pop("RUST_LOG", None)
    process = subprocess.Popen(
        [
            str(binary), "serve", "--listen", "127.0.0.1:0",
            "--data-dir", str(data_dir), "--library", str(library),
            "--set", 'graph.retrain="off"',
            "--set", "jobs.workers=0",
            "--set", "rate_limit.enabled=false",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )
    assert process.stdout is not None
    line = process.stdout.readline().strip()
    assert line.startswith("listening on "), f"serve printed {line!r}"
    base = line.removeprefix("listening on ")
    started = time.monotonic()
    while True:
        try:
            with urllib.request.urlopen(base + "/readyz", timeout=5) as r:
                if r.status == 200:
                    break
        except OSError:
            pass
        assert time.monotonic() - started < READY_TIMEOUT_S, "serve did not become ready"
        time.sleep(0.1)
    yield Server(base, data_dir, process)
    process.terminate()
    try:
        process.wait(timeout=10)
    except subprocess.TimeoutExpired:
        process.kill()
