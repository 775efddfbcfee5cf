"""Engine test fixtures: the test-only nodes, graph helpers, a private cache per test."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import pytest

HERE = pathlib.Path(__file__).resolve().parent
if str(HERE) not in sys.path:
    sys.path.insert(0, str(HERE))

import engine_testnodes  # noqa: E402,F401  (registers the test nodes)


@pytest.fixture
def cache_dir(tmp_path):
    return tmp_path / "cache"


@pytest.fixture
def calls(tmp_path, monkeypatch):
    """Which nodes ran: a callable returning (and forgetting) the node ids run so far."""
    path = tmp_path / "calls.txt"
    monkeypatch.setenv("HG_TEST_CALLS", str(path))

    def read_and_reset() -> list[str]:
        if not path.exists():
            return []
        ids = path.read_text().split()
        path.unlink()
        return sorted(ids)

    return read_and_reset


def write_graph(path: pathlib.Path, doc: dict) -> pathlib.Path:
    doc = {"format": "hairgraph/1", **doc}
    path.write_text(json.dumps(doc, indent=2))
    return path


def run_cli(*args: str, cwd: pathlib.Path | str | None = None, env: dict | None = None,
            timeout: float = 120) -> subprocess.CompletedProcess:
    """``python -m hairgraph ARGS`` in a subprocess with the test nodes loadable."""
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(HERE), e.get("PYTHONPATH", "")])
    e["HAIRGRAPH_PLUGINS"] = "engine_testnodes"
    e.update(env or {})
    return subprocess.run([sys.executable, "-m", "hairgraph", *args], cwd=cwd, env=e, capture_output=True,
                          text=True, timeout=timeout)


def cli_env(extra: dict | None = None) -> dict:
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(HERE), e.get("PYTHONPATH", "")])
    e["HAIRGRAPH_PLUGINS"] = "engine_testnodes"
    e.update(extra or {})
    return e
