"""Defect 6 of issue 18: a run's output files appear together or not at all. A kill at any
rename (an injected SIGKILL in a real child process) leaves either the previous set or a
committed set that the next write completes; a write error leaves the previous set."""

from __future__ import annotations

import json
import os
import signal

import pytest

from hairgraph import Files, HairgraphError
from hairgraph._artefacts import JOURNAL, MANIFEST, STAGING_PREFIX, recover_outputs, write_files

from faults_helpers import run_python

N = 8


def _set(tag: str) -> Files:
    return Files.from_mapping({**{f"layers/part{i}.usda": f"{tag} {i}\n".encode() * (i + 1) for i in range(N)},
                               "groom.usda": f"root {tag}\n".encode()})


def _state(out) -> dict[str, str]:
    files = {}
    for p in sorted(out.rglob("*")):
        rel = p.relative_to(out).as_posix()
        if p.is_file() and not rel.startswith((STAGING_PREFIX, ".")):
            files[rel] = p.read_text().split()[0] if rel != "groom.usda" else p.read_text().split()[1]
    return files


_KILLER = """
import os, signal, sys
import hairgraph._artefacts as art
from hairgraph import Files
n = int(sys.argv[1]); real = os.replace; calls = [0]
def replace(a, b):
    calls[0] += 1
    if calls[0] > n:
        os.kill(os.getpid(), signal.SIGKILL)
    return real(a, b)
os.replace = replace
files = Files.from_mapping({**{f"layers/part{i}.usda": f"B {i}\\n".encode() * (i + 1) for i in range(N)},
                            "groom.usda": b"root B\\n"})
art.write_files(files, OUT)
print("finished")
"""


@pytest.mark.parametrize("renames", range(0, N + 4))
def test_a_kill_at_any_rename_leaves_the_old_set_or_a_set_the_next_write_completes(tmp_path, renames):
    out = tmp_path / "out"
    write_files(_set("A"), out)
    old = _state(out)
    assert set(old.values()) == {"A"}
    code = _KILLER.replace("N)", f"{N})").replace("OUT", repr(str(out)))
    p = run_python(code.replace("sys.argv[1]", str(renames)))
    killed = p.returncode == -signal.SIGKILL
    assert killed == (renames <= N + 2), (renames, p.returncode, p.stderr)  # journal, N + 1 files, manifest
    state = _state(out)
    if killed and not (out / JOURNAL).exists():
        assert state == old  # killed before the commit: the previous set, untouched
    elif not killed:
        assert set(state.values()) == {"B"}
    # the next writer (here: the recovery every write starts with) leaves one whole set
    recover_outputs(out)
    state = _state(out)
    assert set(state.values()) in ({"A"}, {"B"}) and len(state) == N + 1
    assert not any(p.name.startswith(STAGING_PREFIX) for p in out.iterdir())
    assert not (out / JOURNAL).exists()
    manifest = json.loads((out / MANIFEST).read_text())
    assert set(manifest["files"]) == set(state)


def test_a_write_error_while_staging_leaves_the_previous_set(tmp_path, monkeypatch):
    import builtins

    out = tmp_path / "out"
    write_files(_set("A"), out)
    real_open = builtins.open
    count = [0]

    def failing_open(path, mode="r", *a, **k):
        if "w" in mode and STAGING_PREFIX in str(path):
            count[0] += 1
            if count[0] == 3:
                raise OSError(28, "No space left on device")
        return real_open(path, mode, *a, **k)

    monkeypatch.setattr(builtins, "open", failing_open)
    with pytest.raises(HairgraphError, match="No space left on device"):
        write_files(_set("B"), out)
    monkeypatch.undo()
    assert set(_state(out).values()) == {"A"}
    assert not any(p.name.startswith(STAGING_PREFIX) for p in out.iterdir())


def test_a_bad_target_anywhere_in_the_set_writes_nothing(tmp_path):
    out = tmp_path / "out"
    write_files(_set("A"), out)
    (out / "zzz").write_text("a file where the set wants a folder")
    bad = Files.from_mapping({**dict(_set("B").items()), "zzz/late.txt": b"x"})
    with pytest.raises(HairgraphError, match="is a file, not a folder"):
        write_files(bad, out)
    (out / "zzz").unlink()
    assert set(_state(out).values()) == {"A"}


_WRITER = """
import sys
from hairgraph import Files
from hairgraph._artefacts import write_files
for k in range(15):
    write_files(Files.from_mapping({**{f"layers/part{i}.usda": f"{TAG}{k} {i}\\n".encode() * (i + 1)
                                        for i in range(8)}, "groom.usda": f"root {TAG}{k}\\n".encode()}), OUT)
"""


def test_concurrent_writers_of_one_folder_leave_one_whole_set(tmp_path):
    import subprocess
    import sys

    from faults_helpers import cli_env

    out = tmp_path / "out"
    procs = [subprocess.Popen([sys.executable, "-c", _WRITER.replace("TAG", repr(tag)).replace("OUT", repr(str(out)))],
                              env=cli_env(), stderr=subprocess.PIPE, text=True) for tag in ("P", "Q")]
    for p in procs:
        assert p.wait(120) == 0, p.stderr.read()
    state = _state(out)
    assert len(set(state.values())) == 1 and len(state) == N + 1
    manifest = json.loads((out / MANIFEST).read_text())
    import xxhash
    assert {rel: xxhash.xxh3_128_hexdigest((out / rel).read_bytes()) for rel in state} == manifest["files"]
    assert not (out / JOURNAL).exists()
