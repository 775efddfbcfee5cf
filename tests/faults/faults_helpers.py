"""Fault-suite helpers: the CLI and Python in a subprocess with the fault test nodes loadable,
small hostile mesh files."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys

HERE = pathlib.Path(__file__).resolve().parent

#: a triangle whose third corner is vertex 100,000,000: pymeshlab's OBJ reader writes out of
#: bounds and the process dies by SIGSEGV (exit 139) unless the file is refused first
SEGFAULT_OBJ = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 100000000\n"
GOOD_OBJ = b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"


def cli_env(extra: dict | None = None) -> dict:
    e = dict(os.environ)
    e["PYTHONPATH"] = os.pathsep.join([str(HERE), e.get("PYTHONPATH", "")])
    e["HAIRGRAPH_PLUGINS"] = "faults_testnodes"
    e.update(extra or {})
    return e


def run_cli(*args: str, cwd=None, env: dict | None = None, timeout: float = 180) -> subprocess.CompletedProcess:
    """``python -m hairgraph ARGS`` in a subprocess (the fault test nodes loadable)."""
    return subprocess.run([sys.executable, "-m", "hairgraph", *args], cwd=cwd, env=cli_env(env),
                          capture_output=True, text=True, timeout=timeout)


def run_python(code: str, *, env: dict | None = None, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], env=cli_env(env), capture_output=True, text=True,
                          timeout=timeout)
