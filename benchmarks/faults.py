"""The fault campaign of issue 18: hostile inputs and faults against the engine and the node
library, counted per class.

Run: ``python benchmarks/faults.py [--quick] [--only CLASS ...]``. Prints a table (trials,
refused with the engine's own error, ran ok, crashes, hangs, foreign exceptions, partial
output sets, stale or wrong results, refused inputs over the memory budget) and the notes
of each class; exits 1 if any class has a crash, hang, foreign exception, partial set,
stale result or budget overrun. The classes (``tests/faults/campaign.py``):

- ``meshes``: every hostile mesh file (OBJ, OFF, PLY, STL) loaded in a child process;
  also what pymeshlab does with each when the validation is bypassed (the hazard);
- ``captures``: one capture folder per defect class (every hostile mesh as the head, and
  the capture-level classes: manifests, paths, links, images, cameras, folders), all in one
  ``hairgraph batch``: each fails alone;
- ``fuzz``: 10,000 mutants of the shipped graphs through the API, 50 through the CLI;
- ``cache``: every object and entry of a cached run flipped, truncated, emptied, deleted,
  swapped;
- ``kill``: 20 cold runs killed by SIGKILL at random moments, then rerun; plus SIGKILL at
  every rename of an output-set commit (``tests/faults/test_output_sets.py``);
- ``memory``: inputs asking for too much memory under RLIMIT_AS = 3 GiB;
- ``isolation``: the cost of running a capture in a child process (``hairgraph batch``).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parent / "tests" / "faults"), str(HERE.parent / "tests")]

import campaign  # noqa: E402


def meshes(work: pathlib.Path) -> campaign.Tally:
    from hostile_meshes import hostile_meshes

    t0 = time.perf_counter()
    tally = campaign.Tally("hostile mesh files")
    for name, data in hostile_meshes().items():
        (work / name).write_bytes(data)
    code = ("import json, pathlib, sys\nfrom hairgraph import NodeError\nfrom hairgraph.nodes.mesh import load_mesh\n"
            "out = {}\n"
            f"for p in sorted(pathlib.Path({str(work)!r}).iterdir()):\n"
            "    try:\n        load_mesh(p, clean=False); out[p.name] = 'loaded'\n"
            "    except NodeError:\n        out[p.name] = 'refused'\n"
            "    except Exception as e:\n        out[p.name] = 'foreign ' + type(e).__name__\n"
            "print(json.dumps(out))\n")
    p = campaign._py(code, timeout=600)
    if p is None:
        tally.hangs += 1
        return tally
    if p.returncode < 0:
        tally.crashes += 1
        return tally
    for name, status in json.loads(p.stdout.splitlines()[-1]).items():
        tally.trials += 1
        if status == "refused":
            tally.refused += 1
        elif status == "loaded":
            tally.stale += 1  # a hostile file must not load
            tally.note(f"{name}: loaded")
        else:
            tally.foreign += 1
            tally.note(f"{name}: {status}")
    # the hazard: pymeshlab on the same files without the validation, one child each
    hazard = {"segfault": 0, "error": 0, "hang": 0, "loaded": 0, "refused": 0}
    for name in sorted(hostile_meshes()):
        code = ("import hairgraph.nodes.mesh._validate as v\nv.validate_mesh_file = lambda p: v.MeshFileInfo(0, 0)\n"
                "from hairgraph.nodes.mesh import load_mesh\nfrom hairgraph import NodeError, set_memory_limit\n"
                "set_memory_limit(1 << 60)\n"
                f"try:\n    load_mesh({str(work / name)!r}, clean=False); print('loaded')\n"
                "except NodeError:\n    print('refused')\n")
        r = campaign._py(code, timeout=20)
        if r is None:
            hazard["hang"] += 1
        elif r.returncode < 0:
            hazard["segfault"] += 1
        elif r.returncode != 0:
            hazard["error"] += 1
        else:
            hazard[r.stdout.strip() or "loaded"] += 1
    tally.note("without the validation, pymeshlab: " + ", ".join(f"{v} {k}" for k, v in hazard.items()))
    tally.seconds = time.perf_counter() - t0
    return tally


def isolation(work: pathlib.Path, n: int = 4) -> campaign.Tally:
    """The batch of ``n`` small captures through the load graph, isolated and not."""
    from fault_captures import LOAD_GRAPH, write_tiny_capture

    tally = campaign.Tally("isolation cost (batch)")
    shoot = work / "shoot"
    for i in range(n):
        write_tiny_capture(shoot / f"cap{i}", i)
    g = work / "load.json"
    g.write_text(json.dumps(LOAD_GRAPH))
    times = {}
    for mode in ("isolated", "in-process"):
        best = None
        for rep in range(2):
            args = ["batch", str(g), "--captures", str(shoot / "*"), "--out", str(work / f"out-{mode}-{rep}"),
                    "--no-cache", "--quiet"] + (["--no-isolate"] if mode == "in-process" else [])
            t = time.perf_counter()
            p = campaign._cli(*args, timeout=600)
            dt = time.perf_counter() - t
            tally.trials += 1
            if p is None or p.returncode != 0:
                tally.foreign += 1
                tally.note(f"{mode}: {p.stderr[-200:] if p else 'timeout'}")
                continue
            tally.ok += 1
            best = dt if best is None else min(best, dt)
        times[mode] = best
    if all(times.values()):
        tally.note(f"{n} captures: isolated {times['isolated']:.2f} s, in-process {times['in-process']:.2f} s, "
                   f"{(times['isolated'] - times['in-process']) / n:.2f} s per capture for its child process")
    tally.seconds = sum(v or 0 for v in times.values())
    return tally


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smaller counts (fuzz 1,000, kills 5)")
    ap.add_argument("--only", nargs="*", choices=["meshes", "captures", "fuzz", "cache", "kill", "memory",
                                                  "isolation"], help="run only these classes")
    args = ap.parse_args(argv)
    only = set(args.only or ["meshes", "captures", "fuzz", "cache", "kill", "memory", "isolation"])
    tallies = []
    with tempfile.TemporaryDirectory(prefix="hairgraph-faults-") as tmp:
        root = pathlib.Path(tmp)

        def work(name: str) -> pathlib.Path:
            d = root / name
            d.mkdir()
            return d

        if "meshes" in only:
            tallies.append(meshes(work("meshes")))
        if "captures" in only:
            tallies.append(campaign.run_bad_captures(work("captures")))
        if "fuzz" in only:
            tallies.append(campaign.run_graph_fuzz(1000 if args.quick else 10_000, n_cli=10 if args.quick else 50))
        if "cache" in only:
            tallies.append(campaign.run_cache_corruption(work("cache")))
        if "kill" in only:
            tallies.append(campaign.run_kills(work("kill"), 5 if args.quick else 20))
            t0 = time.perf_counter()
            p = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                                str(HERE.parent / "tests" / "faults" / "test_output_sets.py")],
                               capture_output=True, text=True, cwd=HERE.parent)
            k = campaign.Tally("kill -9 (output commit)")
            last = p.stdout.strip().splitlines()[-1] if p.stdout.strip() else ""
            k.trials = sum(int(w) for w, n in zip(last.split(), last.split()[1:]) if n.startswith(("passed", "failed")))
            k.ok = int(last.split()[0]) if "passed" in last and "failed" not in last else 0
            k.partial = k.trials - k.ok
            k.seconds = time.perf_counter() - t0
            tallies.append(k)
        if "memory" in only:
            tallies.append(campaign.run_memory(work("memory")))
        if "isolation" in only:
            tallies.append(isolation(work("isolation")))
    print(campaign.table(tallies))
    for t in tallies:
        for note in t.notes:
            print(f"  {t.name}: {note}")
    return 1 if any(t.bad for t in tallies) else 0


if __name__ == "__main__":
    sys.exit(main())
