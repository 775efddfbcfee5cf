"""The fault campaign of issue 18, as functions: each runs one class of trials and returns a
:class:`Tally`. ``tests/faults/test_campaign.py`` runs them small (and larger with
``--slow``); ``benchmarks/faults.py`` runs them at full size and prints the table.

Every trial is judged the same way: a *crash* is an exit by a signal, a *hang* a trial past
its time limit, a *foreign* exception one that is not the engine's own error (a Python
exception class reaching the user, a traceback), a *partial* output set one whose files
disagree with its manifest or with either the previous or the new run, a *stale or wrong*
result one whose output hash differs from a clean run's.
"""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from typing import Any, Callable

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parents[1]
for p in (str(HERE), str(HERE.parent)):
    if p not in sys.path:
        sys.path.append(p)

from faults_helpers import GOOD_OBJ, cli_env  # noqa: E402
from fault_captures import LOAD_GRAPH, write_tiny_capture  # noqa: E402
from hostile_images import png_bomb  # noqa: E402
from hostile_meshes import hostile_meshes  # noqa: E402

FOREIGN = re.compile(r"Traceback \(most recent call last\)|\b(ValueError|TypeError|KeyError|IndexError|"
                     r"RecursionError|MemoryError|OverflowError|AttributeError|ZeroDivisionError|"
                     r"UnicodeDecodeError|FileNotFoundError|IsADirectoryError|NotADirectoryError|"
                     r"PermissionError|OSError|AssertionError|LinAlgError)\b")


@dataclasses.dataclass
class Tally:
    name: str
    trials: int = 0
    refused: int = 0          # the engine's own error, as wanted
    ok: int = 0               # ran to success (where success is right)
    crashes: int = 0
    hangs: int = 0
    foreign: int = 0
    partial: int = 0
    stale: int = 0
    over_budget: int = 0      # a refused input whose peak memory went over the budget
    seconds: float = 0.0
    notes: list[str] = dataclasses.field(default_factory=list)

    @property
    def bad(self) -> int:
        return self.crashes + self.hangs + self.foreign + self.partial + self.stale + self.over_budget

    def note(self, text: str) -> None:
        if len(self.notes) < 10:
            self.notes.append(text)


def _py(code: str, *, timeout: float, env: dict | None = None) -> subprocess.CompletedProcess | None:
    try:
        return subprocess.run([sys.executable, "-c", code], env=cli_env(env), capture_output=True, text=True,
                              timeout=timeout)
    except subprocess.TimeoutExpired:
        return None


def _cli(*args: str, timeout: float, env: dict | None = None) -> subprocess.CompletedProcess | None:
    try:
        return subprocess.run([sys.executable, "-m", "hairgraph", *args], env=cli_env(env), capture_output=True,
                              text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return None


# --------------------------------------------------------------------------- bad captures


def bad_captures(root: pathlib.Path) -> dict[str, pathlib.Path]:
    """One capture folder per class of defect (generated from a small sound capture):
    every hostile mesh as the head, and the capture-level classes."""
    good = write_tiny_capture(root / "_good")
    out: dict[str, pathlib.Path] = {}

    def variant(name: str, change: Callable[[pathlib.Path, dict], Any]) -> None:
        folder = root / name
        shutil.copytree(good, folder, symlinks=True)
        doc = json.loads((folder / "capture.json").read_text())
        change(folder, doc)
        out[name] = folder

    def manifest(folder: pathlib.Path, doc: dict) -> None:
        (folder / "capture.json").write_text(json.dumps(doc))

    for fname, data in hostile_meshes().items():
        def head(folder, doc, fname=fname, data=data):
            (folder / fname).write_bytes(data)
            doc["head_mesh"] = fname
            manifest(folder, doc)
        variant(f"head-{fname}", head)

    def edit(fn):
        def change(folder, doc):
            fn(folder, doc)
            manifest(folder, doc)
        return change

    outside = root / "_outside"
    outside.mkdir(exist_ok=True)
    (outside / "head.obj").write_bytes((good / "head.obj").read_bytes())
    (outside / "capture.json").write_bytes((good / "capture.json").read_bytes())
    classes: dict[str, Callable] = {
        "manifest-missing": lambda f, d: (f / "capture.json").unlink(),
        "manifest-not-json": lambda f, d: (f / "capture.json").write_text("{nope"),
        "manifest-binary": lambda f, d: (f / "capture.json").write_bytes(bytes(range(256))),
        "manifest-a-list": lambda f, d: (f / "capture.json").write_text("[]"),
        "manifest-deep": lambda f, d: (f / "capture.json").write_text("[" * 100000 + "]" * 100000),
        "manifest-nan": edit(lambda f, d: d["views"][0]["camera"]["t"].__setitem__(0, float("nan"))),
        "manifest-infinity": edit(lambda f, d: d["scalp_boundary"][0].__setitem__(0, float("inf"))),
        "manifest-wrong-format": edit(lambda f, d: d.__setitem__("format", "hairgraph.capture/99")),
        "manifest-linked-from-outside": lambda f, d: ((f / "capture.json").unlink(),
                                                       os.symlink(outside / "capture.json", f / "capture.json")),
        "manifest-a-folder": lambda f, d: ((f / "capture.json").unlink(), (f / "capture.json").mkdir()),
        "manifest-a-fifo": lambda f, d: ((f / "capture.json").unlink(), os.mkfifo(f / "capture.json")),
        "head-missing": lambda f, d: (f / "head.obj").unlink(),
        "head-linked-outside": lambda f, d: ((f / "head.obj").unlink(), os.symlink(outside / "head.obj", f / "head.obj")),
        "head-absolute-path": edit(lambda f, d: d.__setitem__("head_mesh", str(outside / "head.obj"))),
        "head-dotdot-path": edit(lambda f, d: d.__setitem__("head_mesh", "../_outside/head.obj")),
        "head-nul-in-path": edit(lambda f, d: d.__setitem__("head_mesh", "head\u0000.obj")),
        "head-a-folder": lambda f, d: ((f / "head.obj").unlink(), (f / "head.obj").mkdir()),
        "head-a-fifo": lambda f, d: ((f / "head.obj").unlink(), os.mkfifo(f / "head.obj")),
        "head-unknown-format": edit(lambda f, d: (shutil.copy(f / "head.obj", f / "head.xyz"),
                                                  d.__setitem__("head_mesh", "head.xyz"))),
        "shell-index-past-end": lambda f, d: (f / "shell.obj").write_bytes(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9999999\n"),
        "image-missing": lambda f, d: (f / "front.png").unlink(),
        "image-not-an-image": lambda f, d: (f / "front.png").write_bytes(b"this is not a PNG"),
        "image-truncated": lambda f, d: (f / "front.png").write_bytes((f / "front.png").read_bytes()[:60]),
        "image-bomb-30000": lambda f, d: (f / "front.png").write_bytes(png_bomb(30000, 30000)),
        "image-size-not-camera": lambda f, d: (f / "front.png").write_bytes(png_bomb(64, 48, 3)),
        "image-empty-file": lambda f, d: (f / "front.png").write_bytes(b""),
        "mask-size-mismatch": lambda f, d: (f / "front_mask.png").write_bytes(png_bomb(64, 48)),
        "mask-not-an-image": lambda f, d: (f / "front_mask.png").write_bytes(b"\x89PNG garbage"),
        "camera-inside-head": edit(lambda f, d: d["views"][0]["camera"].__setitem__(
            "t", [0.0, 0.0, 0.0] if d["views"][0]["camera"]["R"][1][1] == 0 else
            [-sum(r * c for r, c in zip(row, [0.0, 1600.0, 0.0])) for row in d["views"][0]["camera"]["R"]])),
        "camera-K-singular": edit(lambda f, d: d["views"][0]["camera"].__setitem__("K", [[0, 0, 0], [0, 0, 0], [0, 0, 1]])),
        "camera-K-wrong-shape": edit(lambda f, d: d["views"][0]["camera"].__setitem__("K", [[1, 2], [3, 4]])),
        "camera-R-not-rotation": edit(lambda f, d: d["views"][0]["camera"].__setitem__("R", [[2, 0, 0], [0, 2, 0], [0, 0, 2]])),
        "camera-t-not-numbers": edit(lambda f, d: d["views"][0]["camera"].__setitem__("t", ["a", "b", "c"])),
        "camera-huge-numbers": edit(lambda f, d: d["views"][0]["camera"].__setitem__("t", [1e308, 1e308, 1e308])),
        "camera-missing": edit(lambda f, d: d["views"][0].pop("camera")),
        "views-duplicate-names": edit(lambda f, d: d["views"][1].__setitem__("name", d["views"][0]["name"])),
        "views-empty": edit(lambda f, d: d.__setitem__("views", [])),
        "parting-unknown-view": edit(lambda f, d: d["parting"].__setitem__("view", "nope")),
        "parting-empty-stroke": edit(lambda f, d: d["parting"].__setitem__("stroke", [])),
        "landmarks-not-points": edit(lambda f, d: d.__setitem__("landmarks", {"a": [1, 2]})),
        "boundary-too-short": edit(lambda f, d: d.__setitem__("scalp_boundary", [[0, 0, 0]])),
        "units-unknown": edit(lambda f, d: d.__setitem__("units", "furlong")),
        "folder-link-loop": lambda f, d: (os.symlink("loop2", f / "loop1"), os.symlink("loop1", f / "loop2")),
        "folder-link-to-root": lambda f, d: os.symlink("/", f / "root"),
        "folder-link-to-parent": lambda f, d: os.symlink("..", f / "up"),
        "folder-very-deep": lambda f, d: _deep(f / "deep", 200),
        "folder-fifo": lambda f, d: os.mkfifo(f / "pipe"),
        "folder-not-readable": lambda f, d: None if os.geteuid() == 0 else os.chmod(f, 0),
    }
    for name, change in classes.items():
        variant(name, change)
    return out


def _deep(path: pathlib.Path, depth: int) -> None:
    path.mkdir()
    fd = os.open(path, os.O_RDONLY)
    try:
        for _ in range(depth):
            os.mkdir("d", dir_fd=fd)
            nfd = os.open("d", os.O_RDONLY, dir_fd=fd)
            os.close(fd)
            fd = nfd
    finally:
        os.close(fd)


def run_bad_captures(work: pathlib.Path, names: list[str] | None = None, timeout: float = 900) -> Tally:
    """Every bad capture in one ``hairgraph batch`` (each capture isolated in its own
    process): each must fail alone with the engine's error; the batch exits 1."""
    t0 = time.perf_counter()
    tally = Tally("bad captures")
    caps = bad_captures(work / "captures")
    names = sorted(names) if names else sorted(caps)
    good = work / "captures" / "_good"
    shoot = work / "shoot"
    shoot.mkdir()
    for n in names + ["_good"]:
        os.symlink(caps.get(n, good), shoot / n)
    graph = work / "load.json"
    graph.write_text(json.dumps(LOAD_GRAPH))
    p = _cli("batch", str(graph), "--captures", str(shoot / "*"), "--out", str(work / "out"), "--no-cache",
             "--report", str(work / "batch.json"), "--plain", "--memory-limit", "2G", timeout=timeout)
    tally.trials = len(names)
    if p is None:
        tally.hangs = len(names)
        return tally
    if p.returncode < 0:
        tally.crashes = len(names)
        tally.note(f"the batch died by signal {-p.returncode}")
        return tally
    report = json.loads((work / "batch.json").read_text())
    for c in report["captures"]:
        if c["name"] == "_good":
            if c["status"] != "ok":
                tally.stale += 1
                tally.note(f"the good capture failed: {c['error']}")
            continue
        err = c["error"] or ""
        if c["status"] == "ok":
            tally.ok += 1  # accepted: harmless (e.g. an unreadable folder as root)
            tally.note(f"{c['name']}: accepted")
        elif "killed by SIG" in err:
            tally.crashes += 1
            tally.note(f"{c['name']}: {err[:120]}")
        elif FOREIGN.search(err):
            tally.foreign += 1
            tally.note(f"{c['name']}: {err[:160]}")
        else:
            tally.refused += 1
    if p.returncode != 1:
        tally.note(f"batch exit code {p.returncode}, expected 1")
        tally.foreign += 1
    tally.seconds = time.perf_counter() - t0
    return tally


# --------------------------------------------------------------------------- graph fuzzing

_VALUES = [None, True, 0, -1, 1, 2**63, -2**63, 1e308, -1e308, float("nan"), float("inf"), -float("inf"), 0.5,
           "", "x", "x" * 10000, "$inputs.nope", "$inputs.", "nope.out", "a.b.c", "\u0000", "../../etc/passwd",
           "/", [], [1, 2, 3], [[[]]], {}, {"type": "x"}, {"a": {"b": {"c": {}}}}]


def _deepen(n: int) -> Any:
    v: Any = {}
    for _ in range(n):
        v = {"x": v}
    return v


def mutate(doc: Any, rng: random.Random) -> Any:
    """One random structural mutation of a JSON document (a copy)."""
    doc = json.loads(json.dumps(doc))
    paths: list[tuple[Any, Any]] = []
    stack = [(None, None, doc)]
    while stack:
        parent, key, v = stack.pop()
        paths.append((parent, key))
        if isinstance(v, dict):
            stack.extend((v, k, c) for k, c in v.items())
        elif isinstance(v, list):
            stack.extend((v, i, c) for i, c in enumerate(v))
    for _ in range(rng.randint(1, 3)):
        parent, key = rng.choice(paths)
        if parent is None:
            if rng.random() < 0.1:
                return rng.choice(_VALUES + [_deepen(rng.choice([100, 600, 3000]))])
            continue
        op = rng.random()
        try:
            if op < 0.45:
                parent[key] = rng.choice(_VALUES)
            elif op < 0.6 and isinstance(parent, dict):
                del parent[key]
            elif op < 0.7 and isinstance(parent, dict):
                parent[rng.choice(["", "x y", "$inputs", "nodes", "\u0000", "0"])] = parent.pop(key)
            elif op < 0.8:
                parent[key] = _deepen(rng.choice([10, 80, 600]))
            elif op < 0.9 and isinstance(parent, list) and parent:
                parent.append(parent[0])
            else:
                other = rng.choice(paths)
                if other[0] is not None:
                    parent[key] = json.loads(json.dumps(other[0][other[1]])) if not isinstance(other[0][other[1]], float) \
                        else other[0][other[1]]
        except (KeyError, IndexError, TypeError, RecursionError):
            pass
    return doc


def run_graph_fuzz(n: int, n_cli: int = 50, seed: int = 18) -> Tally:
    """``n`` mutants of the shipped graphs through the API (load, overrides, validate, plan)
    and ``n_cli`` of them through ``hairgraph validate``: only GraphError / HairgraphError."""
    from hairgraph import HairgraphError, load_graph, load_plugins, plan

    load_plugins()
    t0 = time.perf_counter()
    tally = Tally("graph fuzzing")
    rng = random.Random(seed)
    shipped = [json.loads(p.read_text()) for p in sorted((ROOT / "graphs").glob("*.json"))]
    mutants = []
    for i in range(n):
        mutants.append(mutate(rng.choice(shipped), rng))
    for doc in mutants:
        tally.trials += 1
        try:
            g = load_graph(doc, validate=False) if isinstance(doc, dict) else load_graph(doc)
            if rng.random() < 0.3:
                g = g.with_overrides({rng.choice(["grow.step", "x.y", "load.path", "nope"]): rng.choice(_VALUES)})
            g.validate()
            plan(g)
            tally.ok += 1
        except HairgraphError:
            tally.refused += 1
        except Exception as exc:  # noqa: BLE001 - what is counted
            tally.foreign += 1
            tally.note(f"{type(exc).__name__}: {str(exc)[:100]}")
    with tempfile.TemporaryDirectory(prefix="hairgraph-fuzz-") as tmp:
        for i, doc in enumerate(mutants[:n_cli]):
            f = pathlib.Path(tmp) / f"m{i}.json"
            try:
                f.write_text(json.dumps(doc))
            except (ValueError, RecursionError):
                continue
            tally.trials += 1
            p = _cli("validate", str(f), timeout=60)
            if p is None:
                tally.hangs += 1
            elif p.returncode < 0:
                tally.crashes += 1
            elif p.returncode not in (0, 2) or FOREIGN.search(p.stderr):
                tally.foreign += 1
                tally.note(f"cli: {p.stderr.strip()[-160:]}")
            else:
                tally.refused += p.returncode == 2
                tally.ok += p.returncode == 0
    tally.seconds = time.perf_counter() - t0
    return tally


# --------------------------------------------------------------------------- cache corruption


def run_cache_corruption(work: pathlib.Path) -> Tally:
    """Every object and entry of a cached run flipped, truncated, deleted, or swapped with
    another: the rerun must give the clean run's outputs, and the run after it be all hits."""
    from hairgraph import execute, load_graph, load_plugins

    load_plugins()
    t0 = time.perf_counter()
    tally = Tally("cache corruption")
    cap = write_tiny_capture(work / "cap")
    graph = load_graph(LOAD_GRAPH)
    clean_dir = work / "clean"
    ref = execute(graph, {"capture": cap}, cache=clean_dir, out_dir=None)
    want = {k: v["hash"] for k, v in ref.report["outputs"].items()}
    kinds = sorted(p.relative_to(clean_dir).as_posix() for p in clean_dir.glob("objects/*/*")) + \
        sorted(p.relative_to(clean_dir).as_posix() for p in clean_dir.glob("entries/*/*"))
    for target in kinds:
        for mode in ("flip", "truncate", "delete", "swap", "empty"):
            tally.trials += 1
            d = work / f"c{tally.trials}"
            shutil.copytree(clean_dir, d)
            p = d / target
            data = p.read_bytes()
            if mode == "flip":
                i = len(data) // 2
                p.write_bytes(data[:i] + bytes([data[i] ^ 0x55]) + data[i + 1:])
            elif mode == "truncate":
                p.write_bytes(data[: len(data) // 3])
            elif mode == "delete":
                p.unlink()
            elif mode == "empty":
                p.write_bytes(b"")
            else:
                others = [q for q in d.glob(target.split("/")[0] + "/*/*") if q != p]
                if not others:
                    tally.trials -= 1
                    shutil.rmtree(d)
                    continue
                q = others[0]
                a, b = p.read_bytes(), q.read_bytes()
                p.write_bytes(b)
                q.write_bytes(a)
            try:
                again = execute(graph, {"capture": cap}, cache=d, out_dir=None)
                third = execute(graph, {"capture": cap}, cache=d, out_dir=None)
            except Exception as exc:  # noqa: BLE001
                tally.foreign += 1
                tally.note(f"{target} {mode}: {type(exc).__name__}: {exc}"[:160])
                continue
            got = {k: v["hash"] for k, v in again.report["outputs"].items()}
            if got != want:
                tally.stale += 1
                tally.note(f"{target} {mode}: wrong output")
            elif not all(n["cache_hit"] and not n.get("recomputed") for n in third.report["nodes"].values()):
                tally.stale += 1
                tally.note(f"{target} {mode}: still recomputing on the third run")
            else:
                tally.ok += 1
            shutil.rmtree(d)
    tally.seconds = time.perf_counter() - t0
    return tally


# --------------------------------------------------------------------------- kill -9


def _output_state(out: pathlib.Path) -> dict[str, bytes]:
    return {p.relative_to(out).as_posix(): p.read_bytes() for p in sorted(out.rglob("*"))
            if p.is_file() and not p.relative_to(out).as_posix().startswith(".hairgraph-")}


def run_kills(work: pathlib.Path, n: int, seed: int = 9) -> Tally:
    """``n`` cold runs (with a cache and an output folder) killed by SIGKILL at a random
    moment: the output folder holds nothing, the old set or the new set (a committed set is
    completed by the next run), and the rerun gives the clean run's outputs."""
    t0 = time.perf_counter()
    tally = Tally("kill -9 (runs)")
    rng = random.Random(seed)
    cap = write_tiny_capture(work / "cap")
    graph = work / "load.json"
    graph.write_text(json.dumps(LOAD_GRAPH))
    ref_out = work / "ref"
    t = time.perf_counter()
    p = _cli("execute", str(graph), "--input", f"capture={cap}", "--no-cache", "--out", str(ref_out), "--quiet",
             timeout=300)
    if p is None or p.returncode != 0:
        tally.note(f"reference run failed: {p.stderr if p else 'timeout'}")
        tally.stale += 1
        return tally
    duration = time.perf_counter() - t
    want = _output_state(ref_out)
    for i in range(n):
        tally.trials += 1
        cache, out = work / f"k{i}-cache", work / f"k{i}-out"
        child = subprocess.Popen([sys.executable, "-m", "hairgraph", "execute", str(graph), "--input",
                                  f"capture={cap}", "--cache", str(cache), "--out", str(out), "--quiet"],
                                 env=cli_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.05, duration * 1.1))
        child.send_signal(signal.SIGKILL)
        child.wait()
        state = _output_state(out) if out.exists() else {}
        if state and state != want and not (out / ".hairgraph-commit.json").exists():
            tally.partial += 1
            tally.note(f"kill {i}: {len(state)} of {len(want)} files, no commit journal")
        p = _cli("execute", str(graph), "--input", f"capture={cap}", "--cache", str(cache), "--out", str(out),
                 "--quiet", timeout=300)
        if p is None:
            tally.hangs += 1
        elif p.returncode < 0:
            tally.crashes += 1
        elif p.returncode != 0:
            tally.foreign += 1
            tally.note(f"rerun {i}: {p.stderr[-160:]}")
        elif _output_state(out) != want:
            tally.stale += 1
            tally.note(f"rerun {i}: outputs differ")
        elif any(x.name.startswith((".hairgraph-staging-", ".tmp-")) for x in out.rglob("*")):
            tally.partial += 1
            tally.note(f"rerun {i}: leftovers")
        else:
            tally.ok += 1
        shutil.rmtree(cache, ignore_errors=True)
        shutil.rmtree(out, ignore_errors=True)
    tally.seconds = time.perf_counter() - t0
    return tally


# --------------------------------------------------------------------------- memory abuse

#: the process's own peak resident memory: VmHWM (ru_maxrss would include the parent's
#: peak, which Linux carries over fork and exec)
PEAK_CODE = ("def _peak():\n"
             "    for line in open('/proc/self/status'):\n"
             "        if line.startswith('VmHWM:'):\n"
             "            return int(line.split()[1]) * 1024\n"
             "    return 0\n")

_MEMORY_CASES = {
    "png bomb 30000 x 30000": ("from hairgraph.nodes._imageio import read_pixels\n"
                               "read_pixels(BOMB)\n"),
    "voxel edge 0.25 mm": ("from meshes import uv_sphere\nfrom hairgraph.nodes.voxels import hair_region\n"
                           "hair_region(uv_sphere(80.0, rings=8, segments=16), uv_sphere(110.0, rings=8, "
                           "segments=16), edge=0.25)\n"),
    "a billion follicles": ("import numpy as np\nfrom meshes import uv_sphere\n"
                            "from hairgraph.nodes.follicles import hcp\nfrom hairgraph.nodes.types import SurfaceRegion\n"
                            "h = uv_sphere(80.0, rings=8, segments=16)\n"
                            "hcp(SurfaceRegion(h, np.ones(len(h.faces), bool)), count=1_000_000_000)\n"),
    "follicle spacing 0.05 mm": ("import numpy as np\nfrom meshes import uv_sphere\n"
                                 "from hairgraph.nodes.follicles import hcp\nfrom hairgraph.nodes.types import SurfaceRegion\n"
                                 "h = uv_sphere(80.0, rings=8, segments=16)\n"
                                 "hcp(SurfaceRegion(h, np.ones(len(h.faces), bool)), spacing=0.05)\n"),
    "PLY declaring 1e9 vertices": ("from hairgraph.nodes.mesh import load_mesh\nload_mesh(PLY)\n"),
}


def run_memory(work: pathlib.Path, cap_gib: float = 3.0) -> Tally:
    """Each input that asks for too much memory, in a child process whose address space is
    capped (RLIMIT_AS): refused with the engine's error, peak memory under the budget (the
    default budget: a fraction of the cap)."""
    t0 = time.perf_counter()
    tally = Tally("memory abuse (RLIMIT_AS)")
    bomb = work / "bomb.png"
    bomb.write_bytes(png_bomb(30000, 30000))
    ply = work / "huge.ply"
    from hostile_meshes import _ply_binary
    ply.write_bytes(_ply_binary(nv=1_000_000_000))
    cap = int(cap_gib * (1 << 30))
    for name, body in _MEMORY_CASES.items():
        tally.trials += 1
        code = ("import resource, sys\n"
                f"sys.path[:0] = [{str(HERE.parent)!r}]\n"
                + PEAK_CODE +
                f"resource.setrlimit(resource.RLIMIT_AS, ({cap}, resource.RLIM_INFINITY))\n"
                "import hairgraph\nfrom hairgraph import HairgraphError\n"
                "try:\n" + "".join("    " + line + "\n" for line in
                                   body.replace("BOMB", repr(str(bomb))).replace("PLY", repr(str(ply))).splitlines())
                + "    print('NOT REFUSED')\n"
                "except HairgraphError as e:\n    print('REFUSED', e)\n"
                "print('PEAK', _peak(), hairgraph.memory_limit())\n")
        p = _py(code, timeout=300, env={"HAIRGRAPH_MEMORY_LIMIT": ""})
        if p is None:
            tally.hangs += 1
        elif p.returncode < 0:
            tally.crashes += 1
        elif "REFUSED" not in p.stdout or FOREIGN.search(p.stderr + p.stdout):
            tally.foreign += 1
            tally.note(f"{name}: {(p.stdout + p.stderr).strip()[-200:]}")
        else:
            peak, budget = map(int, p.stdout.split("PEAK")[1].split())
            if peak > budget:
                tally.over_budget += 1
                tally.note(f"{name}: peak {peak} over the budget {budget}")
            else:
                tally.refused += 1
                tally.note(f"{name}: peak {peak / 2**20:.0f} MiB, budget {budget / 2**20:.0f} MiB")
    tally.seconds = time.perf_counter() - t0
    return tally


# --------------------------------------------------------------------------- table


def table(tallies: list[Tally]) -> str:
    cols = ("class", "trials", "refused", "ok", "crashes", "hangs", "foreign", "partial", "stale", "over budget",
            "s")
    rows = [cols] + [(t.name, t.trials, t.refused, t.ok, t.crashes, t.hangs, t.foreign, t.partial, t.stale,
                      t.over_budget, f"{t.seconds:.1f}") for t in tallies]
    total = ("total", *(sum(int(r[i]) for r in rows[1:]) for i in range(1, 10)),
             f"{sum(t.seconds for t in tallies):.1f}")
    rows.append(total)
    widths = [max(len(str(r[i])) for r in rows) for i in range(len(cols))]
    lines = ["| " + " | ".join(str(r[i]).ljust(widths[i]) if i == 0 else str(r[i]).rjust(widths[i])
                               for i in range(len(cols))) + " |" for r in rows]
    lines.insert(1, "|" + "|".join("-" * (w + 2) for w in widths) + "|")
    return "\n".join(lines)
