"""Every class of hostile mesh file is refused with an error naming the file, in a child
process, so that a crash (the failure this guards against) fails the test instead of the
test run."""

from __future__ import annotations

import json

from faults_helpers import run_python
from hostile_meshes import good_meshes, hostile_meshes

_LOADER = """
import json, pathlib, sys
from hairgraph import NodeError
from hairgraph.nodes.mesh import load_mesh
done = {}
folder = pathlib.Path(sys.argv[-1]) if len(sys.argv) > 1 else None
for p in sorted(pathlib.Path(FOLDER).iterdir()):
    print("loading", p.name, file=sys.stderr, flush=True)
    try:
        m = load_mesh(p, clean=False)
        done[p.name] = ["loaded", len(m.vertices), len(m.faces)]
    except NodeError as e:
        done[p.name] = ["refused", str(e)]
    except Exception as e:
        done[p.name] = ["foreign", f"{type(e).__name__}: {e}"]
print(json.dumps(done))
"""


def _load_all(folder):
    p = run_python(_LOADER.replace("FOLDER", repr(str(folder))), timeout=300)
    assert p.returncode == 0, f"the loader process died ({p.returncode}) at: {p.stderr.splitlines()[-1:]}"
    return json.loads(p.stdout.splitlines()[-1])


def test_every_hostile_mesh_is_refused_and_every_sound_one_loads(tmp_path):
    bad, good = hostile_meshes(), good_meshes()
    for name, data in {**bad, **good}.items():
        (tmp_path / name).write_bytes(data)
    got = _load_all(tmp_path)
    assert len(bad) >= 60
    for name in bad:
        status = got[name]
        assert status[0] == "refused", (name, status)
        assert name in status[1]
    for name in good:
        assert got[name][0] == "loaded", (name, got[name])
    assert got["good-quad-and-comments.obj"][1:] == [4, 2]


def test_a_non_manifold_head_is_loaded_with_a_warning(tmp_path, caplog):
    import logging

    from hairgraph.nodes.mesh import load_mesh

    # three triangles on one edge (0, 1): a fin
    p = tmp_path / "fin.obj"
    p.write_bytes(b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 -1 0\nv 0 0 1\nf 1 2 3\nf 2 1 4\nf 1 2 5\n")
    with caplog.at_level(logging.WARNING, logger="hairgraph.nodes.mesh"):
        m = load_mesh(p, clean=False)
    assert len(m.faces) == 3
    assert "fin.obj: 1 non-manifold edge(s)" in caplog.text
