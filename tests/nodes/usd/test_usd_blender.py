"""A DCC reads the groom as a user would: Blender's USD importer (``bpy.ops.wm.usd_import``).

Blender ships as a Python module (``pip install bpy``, Python 3.11). It is optional: the test
runs in-process when ``bpy`` imports here, or in another interpreter named by the environment
variable ``HAIRGRAPH_BPY_PYTHON`` (a venv with ``bpy`` whose numpy need not match ours), and is
skipped otherwise.
"""

from __future__ import annotations

import importlib.util
import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from hairgraph.nodes.types import Strands
from hairgraph.nodes.usd import export_groom, validate

# Imports the root layer into an empty scene and prints, as JSON, every Curves object's
# curve sizes and world-space points.
BLENDER_SCRIPT = r"""
import json, sys
import bpy
bpy.ops.wm.read_factory_settings(use_empty=True)
result = bpy.ops.wm.usd_import(filepath=sys.argv[-1])
objects = []
for o in bpy.data.objects:
    if o.type != "CURVES":
        continue
    M = o.matrix_world
    objects.append({"name": o.name,
                    "sizes": [c.points_length for c in o.data.curves],
                    "points": [list(M @ p.position) for p in o.data.points]})
print("HAIRGRAPH-JSON " + json.dumps({"result": sorted(result), "objects": objects}))
"""


def _run_blender(root: pathlib.Path, tmp_path: pathlib.Path) -> dict:
    script = tmp_path / "import_groom.py"
    script.write_text(BLENDER_SCRIPT)
    if importlib.util.find_spec("bpy") is not None:
        python = None
    else:
        python = os.environ.get("HAIRGRAPH_BPY_PYTHON")
        if not python:
            pytest.skip("bpy is not installed (pip install bpy, Python 3.11) and HAIRGRAPH_BPY_PYTHON is not set")
    cmd = [python or sys.executable, str(script), str(root)]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    line = next((ln for ln in proc.stdout.splitlines() if ln.startswith("HAIRGRAPH-JSON ")), None)
    assert line is not None, f"Blender import failed (rc {proc.returncode}):\n{proc.stdout}\n{proc.stderr}"
    return json.loads(line.split(" ", 1)[1])


def test_blender_imports_the_groom(tmp_path):
    rng = np.random.default_rng(0)
    counts = rng.integers(3, 12, 25).astype(np.int32)
    roots = rng.normal(size=(25, 3)) * 60 + np.array([0, 160.0, 0])
    pts = np.repeat(roots, counts, axis=0)
    steps = np.arange(int(counts.sum())) - np.repeat(np.cumsum(counts) - counts, counts)
    pts[:, 1] -= 4.0 * steps
    pts[:, 2] += 1.5 * steps
    strands = Strands(pts.astype(np.float32), counts, np.arange(25, dtype=np.int32), np.ones(25, np.int32))
    files = export_groom(strands)  # metres, Y up
    validate(files)
    for name, blob in files.items():
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_bytes(blob)
    out = _run_blender(tmp_path / "groom.usda", tmp_path)
    assert out["result"] == ["FINISHED"]
    assert len(out["objects"]) == 1
    obj = out["objects"][0]
    assert obj["sizes"] == counts.tolist()
    # Blender is Z up, metres: hairgraph's (x, y, z) mm lands at (x, -z, y) / 1000
    p = strands.points.astype(np.float64) / 1000.0
    expected = np.c_[p[:, 0], -p[:, 2], p[:, 1]]
    np.testing.assert_allclose(np.array(obj["points"]), expected, atol=1e-6)
