"""Native libraries loaded from the engine's worker threads must not break interpreter exit."""

import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent("""
    import threading
    {preload}
    def work():
        import scipy.interpolate  # SciPy's Fortran runtime, loaded by a worker thread
        import pymeshlab
        pymeshlab.MeshSet()
    t = threading.Thread(target=work)
    t.start()
    t.join()
    print("done")
""")


def run(preload: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", SCRIPT.format(preload=preload)], capture_output=True, text=True,
                          timeout=120)


def test_node_library_registration_makes_worker_threads_safe_for_pymeshlab():
    result = run("import hairgraph; hairgraph.load_plugins()")
    assert result.returncode == 0, result.stderr[-2000:]
    assert "done" in result.stdout
