"""Test-suite wide options: ``--slow`` runs the tests marked ``slow`` too (CI does); this folder
on ``sys.path``, so tests import the shared sphere meshes with ``from meshes import ...``."""

import pathlib
import sys

import pytest

HERE = str(pathlib.Path(__file__).resolve().parent)
if HERE not in sys.path:
    sys.path.insert(0, HERE)


def pytest_addoption(parser):
    parser.addoption("--slow", action="store_true", default=False, help="also run tests marked slow")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--slow"):
        return
    skip = pytest.mark.skip(reason="slow: run with --slow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


# --------------------------------------------------------------------------- real test data


def _fetch_cgal_head(dest):
    """Fetch ``data/meshes/head.off`` from Debian's ``libcgal-demo`` package into ``dest``.
    Returns None on success, else the reason it could not be fetched."""
    import io
    import os
    import shutil
    import subprocess
    import tarfile
    import tempfile

    if shutil.which("apt-get") is None:
        return "apt-get is not available to download libcgal-demo"
    with tempfile.TemporaryDirectory(prefix="hairgraph-cgal-") as tmp:
        def download():
            return subprocess.run(["apt-get", "download", "libcgal-demo"], cwd=tmp, capture_output=True,
                                  text=True, timeout=300)
        try:
            result = download()
            if result.returncode != 0 and hasattr(os, "geteuid") and os.geteuid() == 0:
                subprocess.run(["apt-get", "update"], capture_output=True, timeout=300)
                result = download()
        except (OSError, subprocess.TimeoutExpired) as e:
            return f"apt-get download libcgal-demo failed: {e}"
        debs = [f for f in os.listdir(tmp) if f.endswith(".deb")]
        if result.returncode != 0 or not debs:
            return f"apt-get download libcgal-demo failed: {(result.stderr or result.stdout).strip()[-300:]}"
        blob = open(os.path.join(tmp, debs[0]), "rb").read()
    # a .deb is an ar archive; its data.tar.* holds the package's files
    members, pos = {}, 8
    while pos + 60 <= len(blob):
        name = blob[pos:pos + 16].decode().strip().rstrip("/")
        size = int(blob[pos + 48:pos + 58].decode().strip())
        members[name] = blob[pos + 60:pos + 60 + size]
        pos += 60 + size + (size % 2)
    data_name = next((n for n in members if n.startswith("data.tar")), None)
    if data_name is None:
        return "libcgal-demo .deb has no data.tar member"
    try:
        with tarfile.open(fileobj=io.BytesIO(members[data_name])) as outer:
            wanted = "usr/share/doc/libcgal-dev/data.tar.gz"
            member = next(m for m in outer.getmembers() if m.name.lstrip("./") == wanted)
            inner = outer.extractfile(member).read()
        with tarfile.open(fileobj=io.BytesIO(inner)) as data:
            head = data.extractfile("data/meshes/head.off").read()
    except (tarfile.TarError, KeyError, AttributeError, StopIteration) as e:
        return f"libcgal-demo does not hold data/meshes/head.off as expected: {e}"
    try:
        os.makedirs(os.path.dirname(dest), exist_ok=True)
        tmp_dest = f"{dest}.tmp-{os.getpid()}"
        with open(tmp_dest, "wb") as fh:
            fh.write(head)
        os.replace(tmp_dest, dest)
    except OSError as e:
        return f"cannot write the test-data cache {dest}: {e}"
    return None


@pytest.fixture(scope="session")
def cgal_head_off():
    """Path to CGAL's real head scan ``head.off`` (1,487 vertices, Y up, face toward -X,
    triangles wound inward, open at the neck and eyes), cached in $HAIRGRAPH_TEST_DATA or
    ~/.cache/hairgraph-test-data/ (never in the repository)."""
    import os
    import pathlib

    root = pathlib.Path(os.environ.get("HAIRGRAPH_TEST_DATA") or pathlib.Path.home() / ".cache" / "hairgraph-test-data")
    path = root / "cgal" / "head.off"
    if not path.is_file():
        reason = _fetch_cgal_head(str(path))
        if reason is not None:
            pytest.skip(f"CGAL head mesh unavailable: {reason}")
    return path
