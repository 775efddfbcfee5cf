"""Benchmark: shell.visual_hull's speed (NumPy reference and OpenCL kernel) and its error
against the true shell of a synthetic capture, at 5, 8 and 12 views.

The scene is what ``synthetic.capture`` photographs: ``synthetic.head`` (defaults) and a
``synthetic.groom`` (``--strands`` strands), its true shell (``synthetic._shell.hair_shell``,
the closed surface around strands and head that ``synthetic.capture`` gives as
``hair_shell``) and the cameras of ``synthetic.capture``'s ``views`` 5, 8 and 12
(:func:`hairgraph.nodes.synthetic.rig_cameras`) at ``--width`` x ``--height``: the same
framing rule, looking at the same target from the same distance, from more directions:

- 8 views: the five, and three from 40 degrees above the horizon at azimuths 45, 165 and
  285 degrees (0 = the front, +X = the subject's left = 90).
- 12 views: the eight, and four at head height at azimuths 45, 135, 225 and 315 degrees.

Masks:

- ``truth`` (default): each view's silhouette of the true shell united with the head
  mesh's projection (:func:`~hairgraph.nodes.shell._visual_hull.mesh_silhouette`): the
  error then is the visual hull's own, from having few views.
- ``--rendered``: also the capture's own hair masks (``synthetic._capture._hair_coverage``
  above 0.5, as ``synthetic.capture`` makes them) united with the head's projection, as
  ``shell.visual_hull`` forms them: hair masks follow the strands, the true shell stays 3
  mm outside them and bridges the gaps between strands (8 mm closing), so this hull lies
  inside the truth in places; printed as they are and grown by 3 mm (``grow``).

Errors are distances in mm between 40,000 points spread over each surface and the other
surface, above the chin (the frames cut the neck: below the chin the hull stops where the
views' frames do), hull -> truth and truth -> hull, mean and 95th percentile, and the
share of truth points outside the hull by more than a voxel (a correct hull has none).
Timings: the hull from given masks (bounds, carving, meshing), median of ``--repeats``
runs per backend, the carving alone too. Run: ``python benchmarks/bench_visual_hull.py``
(about 2 minutes on 2 cores; ``--width 648 --height 486`` for a quick look).

``--fit-into``: instead, at 5 views, the hull's errors before and after ``mesh.fit_into``
(:func:`~hairgraph.nodes.mesh.fit_into_mesh`, ``--fit-iterations`` and ``--fit-smoothing``, into the silhouettes the
hull was carved from, grown as the hull was), its vertices outside a silhouette before and
after and its time: from the true-shell masks, and from the rendered hair masks (grow 0 and
3 mm); ``--tilt DEG`` adds a case where the front camera's pose is off by that rotation
(calibration error: the views disagree) for the true-shell masks.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from hairgraph.nodes.shell._visual_hull import (carve_numpy, carve_opencl, hull_bounds, hull_grid,
                                                mesh_silhouette, visual_hull_mesh)
from hairgraph.nodes.types import Capture, Image, View

def frame_points(head, strands) -> np.ndarray:
    """What synthetic.capture frames: the strands and the head above 10 mm under the chin."""
    mesh = head.mesh
    chin = min(v[1] for v in head.landmarks.values())
    return np.vstack([np.asarray(strands.points, np.float64), mesh.vertices[mesh.vertices[:, 1] > chin - 10.0]])


def bare_capture(cams: dict, silhouettes) -> Capture:
    """A capture of views alone, the silhouettes as their masks."""
    views = tuple(View(n, Image(np.zeros((1, 1, 1), np.float32)), c, s) for (n, c), s in zip(cams.items(), silhouettes))
    return Capture(views, None, None, None, np.zeros((0, 3)), "", np.zeros((0, 2)))


def errors(hull, truth, *, above: float, voxel: float, count: int = 40000) -> dict:
    """Two-way surface distances above ``above`` (y, mm) and the share of truth outside."""
    from hairgraph.nodes.scalp import closest_points
    from hairgraph.nodes.shell._reference import sample_surface
    from hairgraph.nodes.voxels import inside_mesh

    a = sample_surface(hull, count, seed=0)
    a = a[a[:, 1] > above]
    b = sample_surface(truth, count, seed=1)
    b = b[b[:, 1] > above]
    to_truth = closest_points(truth, a)[2]
    to_hull = closest_points(hull, b)[2]
    out = ~inside_mesh(hull, b)
    return {"hull_truth_mean": float(to_truth.mean()), "hull_truth_p95": float(np.percentile(to_truth, 95)),
            "truth_hull_mean": float(to_hull.mean()), "truth_hull_p95": float(np.percentile(to_hull, 95)),
            "truth_outside": float((out & (to_hull > voxel)).mean()),
            "truth_outside_4mm": float((out & (to_hull > 4.0)).mean())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--width", type=int, default=2592)
    parser.add_argument("--height", type=int, default=1944)
    parser.add_argument("--voxel", type=float, default=1.0)
    parser.add_argument("--strands", type=int, default=8000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--rendered", action="store_true", help="also the capture's own (rendered) hair masks")
    parser.add_argument("--no-numpy", action="store_true", help="time the OpenCL kernel only")
    parser.add_argument("--no-errors", action="store_true", help="timings only")
    parser.add_argument("--fit-into", action="store_true", help="the hull's error before and after mesh.fit_into")
    parser.add_argument("--tilt", type=float, default=0.0, help="with --fit-into: the front camera off by DEG")
    parser.add_argument("--fit-iterations", type=int, default=30, help="with --fit-into: its iterations")
    parser.add_argument("--fit-smoothing", type=int, default=1, help="with --fit-into: its smoothing passes")
    args = parser.parse_args()

    from hairgraph.nodes import _opencl
    from hairgraph.nodes.synthetic import groom, head
    from hairgraph.nodes.synthetic import rig_cameras
    from hairgraph.nodes.synthetic._shell import hair_shell

    t0 = time.perf_counter()
    h = head().head
    g = groom(h, count=args.strands, points=100)
    truth = hair_shell(g.strands, h.mesh)
    chin = min(v[1] for v in h.landmarks.values())
    frame = frame_points(h, g.strands)
    cams5 = rig_cameras(frame, width=args.width, height=args.height, views=5)
    print(f"scene: head {len(h.mesh.faces)} faces, {args.strands} strands, true shell {len(truth.faces)} faces "
          f"({time.perf_counter() - t0:.0f} s); views {args.width} x {args.height}, voxels {args.voxel:g} mm")

    def silhouettes(cams):
        return [mesh_silhouette(truth, c) | mesh_silhouette(h.mesh, c) for c in cams.values()]

    # ---------------------------------------------------------------- speed, 5 views
    sil5 = silhouettes(cams5)
    if args.fit_into:
        fit_into_report(args, cams5, sil5, truth, h, g, chin)
        return
    cap5 = bare_capture(cams5, sil5)
    lo, hi = hull_bounds(list(cams5.values()), sil5)
    origin, shape = hull_grid(lo, hi, args.voxel)
    import os

    print(f"grid {' x '.join(map(str, shape))} = {np.prod(shape) / 1e6:.1f} M voxels; {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.1f} (timings are wall clock: a loaded machine slows them)")
    backends = ["opencl"] if _opencl.available() else []
    if not args.no_numpy:
        backends.append("numpy")
    occ = {}
    for backend in backends:
        carve = carve_opencl if backend == "opencl" else carve_numpy
        carve(sil5, list(cams5.values()), origin, args.voxel, shape)  # warm-up: kernel build, page faults
        carving, total, cpu = [], [], []
        for _ in range(args.repeats):
            t = time.perf_counter()
            occ[backend] = carve(sil5, list(cams5.values()), origin, args.voxel, shape)
            carving.append(time.perf_counter() - t)
            t, c = time.perf_counter(), time.process_time()
            mesh, _ = visual_hull_mesh(cap5, voxel_size=args.voxel, use_head=False, backend=backend)
            total.append(time.perf_counter() - t)
            cpu.append(time.process_time() - c)
        print(f"{backend:<7} carving {statistics.median(carving):6.2f} s, hull (bounds + carving + mesh) "
              f"{statistics.median(total):6.2f} s wall, {statistics.median(cpu):6.2f} s CPU (medians of "
              f"{args.repeats}); {len(mesh.faces)} faces")
    if len(occ) == 2:
        print(f"numpy and opencl occupancies equal: {np.array_equal(occ['numpy'], occ['opencl'])}")
    if args.no_errors:
        return

    # ---------------------------------------------------------------- error, 5 / 8 / 12 views
    print(f"\nerror above the chin (y > {chin:.0f} mm), mm: hull->truth mean / p95, truth->hull mean / p95, "
          f"truth outside the hull by > 1 voxel / by > 4 mm")
    sets = {n: rig_cameras(frame, width=args.width, height=args.height, views=n) for n in (5, 8, 12)}
    for n, cams in sets.items():
        sil = sil5 if n == 5 else silhouettes(cams)
        hull, _ = visual_hull_mesh(bare_capture(cams, sil), voxel_size=args.voxel, use_head=False)
        e = errors(hull, truth, above=chin, voxel=args.voxel)
        print(f"{n:2d} views, true-shell masks: {e['hull_truth_mean']:5.2f} / {e['hull_truth_p95']:5.2f}   "
              f"{e['truth_hull_mean']:5.2f} / {e['truth_hull_p95']:5.2f}   {100 * e['truth_outside']:.2f}% / "
              f"{100 * e['truth_outside_4mm']:.2f}%")
    if args.rendered:
        from hairgraph.nodes.synthetic._capture import PHOTO_AMBIENT, PHOTO_LIGHTS, _hair_coverage
        import dataclasses

        params = {"width_mm": 0.08, "lights": PHOTO_LIGHTS, "ambient": PHOTO_AMBIENT}
        bare = dataclasses.replace(g.strands, widths=None)
        for n in (5, 12):
            cams = sets[n]
            t = time.perf_counter()
            sil = [(_hair_coverage(bare, c, h.mesh, params, "auto", 0) > 0.5) | mesh_silhouette(h.mesh, c)
                   for c in cams.values()]
            for grow in (0.0, 3.0):
                hull, _ = visual_hull_mesh(bare_capture(cams, sil), voxel_size=args.voxel, use_head=False, grow=grow)
                e = errors(hull, truth, above=chin, voxel=args.voxel)
                print(f"{n:2d} views, rendered hair masks + head, grow {grow:g} mm ({time.perf_counter() - t:.0f} s): "
                      f"{e['hull_truth_mean']:5.2f} / {e['hull_truth_p95']:5.2f}   "
                      f"{e['truth_hull_mean']:5.2f} / {e['truth_hull_p95']:5.2f}   "
                      f"{100 * e['truth_outside']:.2f}% / {100 * e['truth_outside_4mm']:.2f}%")


def fit_into_report(args, cams, sil, truth, h, g, chin) -> None:
    """The 5-view hull's error against the true shell before and after mesh.fit_into."""
    import dataclasses

    from scipy.spatial.transform import Rotation

    from hairgraph.nodes.mesh import fit_into_mesh
    from hairgraph.nodes.shell._visual_hull import grow_silhouettes

    print(f"\n5 views, error above the chin (y > {chin:.0f} mm), mm: hull->truth mean / p95, truth->hull mean / "
          f"p95, truth outside the hull by > 1 voxel / by > 4 mm; vertices outside a silhouette")

    def row(label, e, extra=""):
        print(f"  {label:<24} {e['hull_truth_mean']:5.2f} / {e['hull_truth_p95']:5.2f}   "
              f"{e['truth_hull_mean']:5.2f} / {e['truth_hull_p95']:5.2f}   {100 * e['truth_outside']:5.2f}% / "
              f"{100 * e['truth_outside_4mm']:5.2f}%  {extra}")

    def case(title, carve_cams, sil_, fit_cams=None, grow=0.0):
        fit_cams = fit_cams or carve_cams
        t = time.perf_counter()
        hull, _ = visual_hull_mesh(bare_capture(carve_cams, sil_), voxel_size=args.voxel, use_head=False, grow=grow)
        t_hull = time.perf_counter() - t
        t = time.perf_counter()
        fit_sil = grow_silhouettes(sil_, list(fit_cams.values()), hull.vertices.mean(axis=0), grow) if grow > 0 else sil_
        fitted, r = fit_into_mesh(hull, fit_sil, list(fit_cams.values()), names=list(fit_cams),
                                  iterations=args.fit_iterations, smoothing=args.fit_smoothing)
        t_fit = time.perf_counter() - t
        print(f"{title}: hull {len(hull.vertices)} vertices ({t_hull:.1f} s); fit_into {r.iterations} rounds, "
              f"{t_fit:.1f} s, moves mean {r.mean_move:.2f} / largest {r.max_move:.2f} mm, {r.folded_faces} folds")
        row("hull", errors(hull, truth, above=chin, voxel=args.voxel),
            f"{r.outside_before} of {r.vertices} ({100 * r.outside_before / r.vertices:.1f}%)")
        row("hull + fit_into", errors(fitted, truth, above=chin, voxel=args.voxel),
            f"{r.outside_after} of {r.vertices}")

    case("true-shell masks", cams, sil)
    if args.tilt:
        # the masks are the true views'; the front camera the rig believes in is turned by --tilt degrees
        front = next(iter(cams))
        c = cams[front]
        R = Rotation.from_euler("y", args.tilt, degrees=True).as_matrix() @ c.R
        wrong = {**cams, front: dataclasses.replace(c, R=R, t=-R @ c.center)}  # turned about its centre
        case(f"true-shell masks, {front} camera off by {args.tilt:g} deg", wrong, sil)
    if args.rendered:
        from hairgraph.nodes.synthetic._capture import PHOTO_AMBIENT, PHOTO_LIGHTS, _hair_coverage

        params = {"width_mm": 0.08, "lights": PHOTO_LIGHTS, "ambient": PHOTO_AMBIENT}
        bare = dataclasses.replace(g.strands, widths=None)
        rsil = [(_hair_coverage(bare, c, h.mesh, params, "auto", 0) > 0.5) | mesh_silhouette(h.mesh, c)
                for c in cams.values()]
        for grow in (0.0, 3.0):
            case(f"rendered hair masks + head, grow {grow:g} mm", cams, rsil, grow=grow)


if __name__ == "__main__":
    main()
