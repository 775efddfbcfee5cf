"""Benchmark: mesh.fit_template (the default template, the synthetic head) fitted to synthetic
captures of *other* heads, against those heads.

Each deformed head (:data:`HEADS`) is ``synthetic.head`` at another scale, deformed by a smooth
map of space (an anisotropic stretch, a taper, Gaussian bumps on the jaw, forehead or cheeks, a
turn and a shift); a short groom grown on the undeformed head is carried along by the same map
(so no strand enters the head), and ``synthetic.capture`` photographs the pair. Each view's
head mask is the true head's projection less the hair mask (what a skin segmentation gives);
the capture's head mesh is removed. The fit sees the photographs, masks, cameras and landmarks
only: the capture's 3D landmarks (``3d``), the same with ``--noise`` mm of Gaussian noise on
each axis (``3d~``, as landmarks picked by hand), or only its views' 2D landmarks, triangulated
(``2d``: the ones hair hides and those one view sees are lost).

Printed per head and landmark source: the distances fitted -> true and true -> fitted over the
face and scalp (the vertices at or above the true chin; the neck below it and its cut left
out), mean / p95 mm, after the similarity alone, after the landmark warp, and fitted (issue
16's target: mean < 3 mm); the landmarks used; folded faces; the share of vertices outside the
visual hull; the fit's time (median of ``--repeat`` runs).

Run: ``python benchmarks/bench_fit_template.py`` (``--width 1296 --height 972``, ``--heads A B``,
``--strands 3000``, ``--repeat 3``).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

import numpy as np

#: the deformed heads: scale, stretch (x, y, z), taper (x widening per mm of height), bumps
#: (centre mm at scale 1, sigma mm, amplitude mm, axis, mirrored in x), rotation (xyz degrees), shift mm
HEADS = {
    # 6% larger, 5% wider, 4% shorter, the jaw 8 mm wider each side, the forehead 6 mm fuller
    "A": dict(scale=1.06, stretch=(1.05, 0.96, 1.0), taper=0.0,
              bumps=[((52.0, -80.0, 15.0), 22.0, 8.0, 0, True), ((0.0, 35.0, 80.0), 25.0, 6.0, 2, False)],
              rot=(4.0, -6.0, 3.0), shift=(5.0, -8.0, 10.0)),
    # 6% smaller, narrower, taller and deeper, wider at the top, hollow cheeks (5 mm)
    "B": dict(scale=0.94, stretch=(0.95, 1.05, 1.04), taper=0.0015,
              bumps=[((45.0, -40.0, 55.0), 20.0, -5.0, 0, True)], rot=(-5.0, 8.0, -2.0), shift=(-6.0, 4.0, -5.0)),
    # the template's size, a longer face (the chin 8 mm lower), a flatter back of the head
    "C": dict(scale=1.0, stretch=(1.0, 1.0, 0.97), taper=0.0,
              bumps=[((0.0, -100.0, 50.0), 25.0, -8.0, 1, False), ((0.0, 20.0, -100.0), 35.0, 6.0, 2, False)],
              rot=(0.0, 3.0, 0.0), shift=(0.0, 0.0, 0.0)),
}


def deformation(*, scale, stretch, taper, bumps, rot, shift):
    """The smooth map of space of one of :data:`HEADS` (about the scaled skull centre)."""
    from scipy.spatial.transform import Rotation

    from hairgraph.nodes.synthetic._head import SKULL_CENTER

    c = SKULL_CENTER * scale
    R = Rotation.from_euler("xyz", rot, degrees=True).as_matrix()

    def f(p):
        p = np.asarray(p, np.float64)
        q = p.copy()
        for centre, sigma, amp, axis, mirror in bumps:
            for sx in ((-1.0, 1.0) if mirror else (1.0,)):
                cc = np.asarray(centre, np.float64) * [sx, 1.0, 1.0] * scale
                g = np.exp(-np.sum((p - cc) ** 2, axis=-1) / (2.0 * (sigma * scale) ** 2))
                q[..., axis] += (sx if axis == 0 else 1.0) * amp * g
        q = c + (q - c) * np.asarray(stretch)
        q[..., 0] = c[0] + (q[..., 0] - c[0]) * (1.0 + taper * (p[..., 1] - c[1]))
        return (q - c) @ R.T + c + np.asarray(shift)

    return f


def deformed_capture(params, *, width=648, height=486, count=1000, points=24, length=120.0, hair_width=3.0,
                     seed=3, resolution=3.0, triangles=9000):
    """(capture, true head mesh, true landmarks) of a head of :data:`HEADS` (see the module)."""
    from hairgraph.nodes.mesh import mesh_from_arrays
    from hairgraph.nodes.shell._visual_hull import mesh_silhouette
    from hairgraph.nodes.synthetic import build_head, capture, groom

    f = deformation(**params)
    model = build_head(scale=params["scale"], resolution=resolution, triangles=triangles)
    truth = mesh_from_arrays(f(model.mesh.vertices), model.mesh.faces)
    lm = {k: f(np.asarray(v)).tolist() for k, v in model.landmarks.items()}
    g = groom(model, count=count, points=points, length=length, seed=seed)
    strands = dataclasses.replace(g.strands, points=f(g.strands.points).astype(np.float32))
    moved = dataclasses.replace(model, mesh=truth, landmarks=lm, scalp_boundary=f(model.scalp_boundary),
                                parting=f(model.parting))
    # (traces: cheaper than the shell mesh, and dropped with it below)
    cap = capture(moved, strands, None, width=width, height=height, hair_width=hair_width, folder="",
                  shell="traces", seed=seed).capture
    views = tuple(dataclasses.replace(v, head_mask=mesh_silhouette(truth, v.camera) & ~v.mask) for v in cap.views)
    return dataclasses.replace(cap, views=views, head=None, shell=None, traces=None), truth, lm


def surface_errors(fitted, faces, truth, lm) -> dict:
    """Distances (mm) fitted -> true (``fit_*``) and true -> fitted (``true_*``) over the face
    and scalp: the vertices at or above the true chin. Mean and 95th percentile."""
    from hairgraph.nodes.mesh import mesh_from_arrays
    from hairgraph.nodes.scalp import closest_points

    fitted = np.asarray(fitted, np.float64)
    chin = lm["chin"][1]
    fm = mesh_from_arrays(fitted, faces)
    a = fitted[fitted[:, 1] >= chin]
    b = truth.vertices[truth.vertices[:, 1] >= chin]
    da = np.linalg.norm(closest_points(truth, a)[0] - a, axis=1)
    db = np.linalg.norm(closest_points(fm, b)[0] - b, axis=1)
    return {"fit_mean": float(da.mean()), "fit_p95": float(np.percentile(da, 95)), "true_mean": float(db.mean()),
            "true_p95": float(np.percentile(db, 95))}


def main(argv=None) -> int:
    from hairgraph.nodes.mesh import fit_head
    from hairgraph.nodes.mesh._fit_template import default_template

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--heads", nargs="+", default=["A", "B", "C"], choices=sorted(HEADS))
    ap.add_argument("--width", type=int, default=648)
    ap.add_argument("--height", type=int, default=486)
    ap.add_argument("--strands", type=int, default=1000)
    ap.add_argument("--repeat", type=int, default=1, help="fits timed per case (the median is printed)")
    ap.add_argument("--triangles", type=int, default=20000, help="the default template's triangles")
    ap.add_argument("--resolution", type=float, default=2.0, help="the default template's grid (mm)")
    ap.add_argument("--noise", type=float, default=2.0, help="noise (mm, per axis) on the 3D landmarks of row 3d~")
    args = ap.parse_args(argv)
    template, tlm = default_template(args.resolution, args.triangles)
    print(f"template: the synthetic head, {len(template.faces)} triangles; photographs {args.width} x {args.height}, "
          f"{args.strands} strands")
    print("distances over the face and scalp, mean / p95 mm: fitted -> true | true -> fitted")
    print(f"{'head':<5}{'lm':<4}{'n':>3} {'similarity':>23} {'landmark warp':>23} {'fitted':>23} "
          f"{'folds':>6} {'out':>6} {'time s':>7}")
    for name in args.heads:
        cap, truth, lm = deformed_capture(HEADS[name], width=args.width, height=args.height, count=args.strands)
        rng = np.random.default_rng(7)
        noisy = {k: (np.asarray(v) + rng.normal(scale=args.noise, size=3)).tolist() for k, v in cap.landmarks.items()}
        for source in ("3d", "3d~", "2d"):
            c = (cap if source == "3d" else dataclasses.replace(cap, landmarks=noisy) if source == "3d~"
                 else dataclasses.replace(cap, landmarks={}))
            times = []
            for _ in range(max(args.repeat, 1)):
                t = time.perf_counter()
                fitted, rep = fit_head(template, tlm, c)
                times.append(time.perf_counter() - t)
            cols = []
            for v in (rep.similarity_vertices, rep.warp_vertices, fitted.vertices):
                e = surface_errors(v, template.faces, truth, lm)
                cols.append(f"{e['fit_mean']:4.2f}/{e['fit_p95']:5.2f} | {e['true_mean']:4.2f}/{e['true_p95']:5.2f}")
            print(f"{name:<5}{source:<4}{len(rep.landmarks):>3} {cols[0]:>23} {cols[1]:>23} {cols[2]:>23} "
                  f"{rep.folded_faces:>6} {100 * rep.outside_hull:5.1f}% {statistics.median(times):7.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
