"""The shell as the paper builds it: horizontal sections of the traces, spline-interpolated
per section, triangulated between consecutive sections (paper §3)."""

from __future__ import annotations

import numpy as np

from hairgraph import NodeError

from ._traces import fit_sphere_center, resample_traces, trace_spacing

__all__ = ["section_shell"]


def _crossings(traces: list[np.ndarray], levels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where the trace segments cross the planes y = levels: the level index and the
    point (x, z) of every crossing."""
    seg_a = np.concatenate([t[:-1] for t in traces])
    seg_b = np.concatenate([t[1:] for t in traces])
    ya, yb = seg_a[:, 1], seg_b[:, 1]
    lo, hi = np.minimum(ya, yb), np.maximum(ya, yb)
    # half-open [lo, hi) so a trace point exactly on a level counts once
    first = np.searchsorted(levels, lo, "left")
    last = np.searchsorted(levels, hi, "left")
    n = np.maximum(last - first, 0) * (hi > lo)
    seg = np.repeat(np.arange(len(seg_a)), n)
    lev = np.repeat(first, n) + (np.arange(int(n.sum())) - np.repeat(np.cumsum(n) - n, n))
    u = (levels[lev] - ya[seg]) / (yb[seg] - ya[seg])
    p = seg_a[seg] + u[:, None] * (seg_b[seg] - seg_a[seg])
    return lev, p[:, [0, 2]]


def _section_arcs(phi: np.ndarray, r: np.ndarray, max_gap: float, merge: float):
    """Split one section's crossings (sorted by angle) into arcs at gaps wider than
    ``max_gap`` mm; near-coincident crossings (closer than ``merge`` mm) are averaged.
    Returns a list of (phi, r, closed)."""
    order = np.argsort(phi)
    phi, r = phi[order], r[order]
    # merge crossings closer than `merge` along the section (traces meeting at the crown)
    keep_phi, keep_r = [phi[0]], [r[0]]
    counts = [1]
    for a, b in zip(phi[1:], r[1:]):
        if (a - keep_phi[-1]) * max(b, keep_r[-1]) < merge:
            c = counts[-1]
            keep_phi[-1] = (keep_phi[-1] * c + a) / (c + 1)
            keep_r[-1] = (keep_r[-1] * c + b) / (c + 1)
            counts[-1] += 1
        else:
            keep_phi.append(a)
            keep_r.append(b)
            counts.append(1)
    phi, r = np.array(keep_phi), np.array(keep_r)
    if len(phi) > 1 and (phi[0] + 2 * np.pi - phi[-1]) * max(r[0], r[-1]) < merge:
        phi, r = phi[:-1], r[:-1]
    if len(phi) < 2:
        return []
    gaps = np.diff(np.r_[phi, phi[0] + 2 * np.pi]) * np.maximum(r, np.roll(r, -1))
    wide = np.flatnonzero(gaps > max_gap)
    if len(wide) == 0:
        return [(phi, r, True)] if len(phi) >= 3 else []
    arcs = []
    # arcs start after each wide gap and end at the next one
    for w0, w1 in zip(wide, np.roll(wide, -1)):
        idx = (np.arange(w0 + 1, w0 + 1 + ((w1 - w0 - 1) % len(phi)) + 1)) % len(phi)
        p = np.unwrap(phi[idx])
        if len(idx) >= 2:
            arcs.append((p, r[idx], False))
    return arcs


def _arc_radius(phi: np.ndarray, r: np.ndarray, closed: bool, query: np.ndarray) -> np.ndarray:
    """The section's radius at angles ``query`` by cubic spline interpolation through the
    crossings (periodic for a closed section); NaN outside an open arc."""
    from scipy.interpolate import CubicSpline, make_interp_spline

    if closed:
        spline = CubicSpline(np.r_[phi, phi[0] + 2 * np.pi], np.r_[r, r[0]], bc_type="periodic")
        return spline(np.mod(query - phi[0], 2 * np.pi) + phi[0])
    k = min(3, len(phi) - 1)
    spline = make_interp_spline(phi, r, k=k)
    q = np.mod(query - phi[0], 2 * np.pi) + phi[0]
    out = np.full(len(query), np.nan)
    ok = q <= phi[-1] + 1e-12
    out[ok] = spline(q[ok])
    return out


def section_shell(traces: list[np.ndarray], *, center=None, section_step: float = 2.0, edge: float = 2.0,
                  max_gap: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces of the shell through the traces, from horizontal sections.

    Every plane y = const, ``section_step`` mm apart, cuts the traces in a set of points (a
    trace that lies in a horizontal plane is a section of its own, at its height);
    around the vertical axis through ``center`` (default: the centre of the best fitting
    sphere) each section is a curve r(phi), interpolated by a cubic spline through its
    points (periodic when the section goes all the way round; open where two neighbouring
    points are more than ``max_gap`` mm apart, default three trace spacings: the face).
    Consecutive sections are sampled at the same angles, about ``edge`` mm apart, and
    joined by triangles; the topmost closed section is closed by a fan to the traces'
    highest point. Assumes each section is star-shaped around the axis, as a head is.
    """
    pts, owner = resample_traces(traces, 1.0)
    spacing = trace_spacing(pts, owner)
    gap = 3.0 * spacing if max_gap is None else float(max_gap)
    c = fit_sphere_center(pts) if center is None else np.asarray(center, np.float64)
    y_lo, y_hi = min(t[:, 1].min() for t in traces), max(t[:, 1].max() for t in traces)
    # a trace lying in a horizontal plane is a section already (at its own height); the
    # others are cut by planes section_step apart
    # (flat: a height spread, noise included, under a quarter step or 2% of its width)
    flat = [np.std(t[:, 1]) < max(0.25 * section_step, 0.02 * np.ptp(t[:, [0, 2]], axis=0).max()) for t in traces]
    sloped = [t for t, f in zip(traces, flat) if not f]
    grid_levels = np.arange(np.ceil(y_lo / section_step) * section_step, y_hi, section_step)
    lev, xz = _crossings(sloped, grid_levels) if sloped else (np.zeros(0, np.int64), np.zeros((0, 2)))
    ys, lev_parts, xz_parts = [grid_levels], [lev], [xz]
    for t, f in zip(traces, flat):
        if f:
            dense, _ = resample_traces([t], 0.5 * edge)
            lev_parts.append(np.full(len(dense), len(np.concatenate(ys))))
            ys.append([t[:, 1].mean()])
            xz_parts.append(dense[:, [0, 2]])
    levels = np.concatenate(ys)
    lev, xz = np.concatenate(lev_parts), np.concatenate(xz_parts)
    # sort the levels (merging those within a tenth of a step) and keep those with points
    order = np.argsort(levels, kind="stable")
    rank = np.empty(len(levels), np.int64)
    rank[order] = np.arange(len(levels))
    sorted_y = levels[order]
    group = np.r_[0, np.cumsum(np.diff(sorted_y) > 0.1 * section_step)]
    lev = group[rank[lev]]
    used = np.unique(lev)
    levels = np.array([sorted_y[group == g].mean() for g in used])
    lev = np.searchsorted(used, lev)
    if len(levels) < 2:
        raise NodeError(f"the traces span {y_hi - y_lo:.1f} mm in height: too little for sections "
                        f"{section_step} mm apart", input="traces")
    d = xz - c[[0, 2]]
    phi_all = np.arctan2(d[:, 0], d[:, 1])
    r_all = np.hypot(d[:, 0], d[:, 1])
    n_phi = max(int(np.ceil(2 * np.pi * max(r_all.max(initial=1.0), 1.0) / edge)), 16)
    grid_phi = np.arange(n_phi) * 2 * np.pi / n_phi - np.pi
    radius = np.full((len(levels), n_phi), np.nan)
    closed = np.zeros(len(levels), bool)
    for i in range(len(levels)):
        sel = lev == i
        if sel.sum() < 2:
            continue
        for arc_phi, arc_r, is_closed in _section_arcs(phi_all[sel], r_all[sel], gap, 0.5):
            val = _arc_radius(arc_phi, arc_r, is_closed, grid_phi)
            fill = np.isfinite(val) & np.isnan(radius[i])
            radius[i, fill] = val[fill]
            closed[i] |= is_closed
    valid = np.isfinite(radius) & (radius > 0)
    if valid.sum() < 3:
        raise NodeError("the traces give no usable horizontal sections", input="traces")
    # grid vertices
    ids = np.full(radius.shape, -1, np.int64)
    ids[valid] = np.arange(int(valid.sum()))
    ii, jj = np.nonzero(valid)
    verts = np.stack([c[0] + radius[ii, jj] * np.sin(grid_phi[jj]), levels[ii],
                      c[2] + radius[ii, jj] * np.cos(grid_phi[jj])], 1)
    # quads between consecutive sections, split along the shorter diagonal
    a, b = ids[:-1], np.roll(ids, -1, axis=1)[:-1]
    cc, dd = ids[1:], np.roll(ids, -1, axis=1)[1:]
    a, b, cc, dd = (x.reshape(-1) for x in (a, b, cc, dd))
    faces = []
    full = (a >= 0) & (b >= 0) & (cc >= 0) & (dd >= 0)
    diag_ad = np.linalg.norm(verts[a[full]] - verts[dd[full]], axis=1)
    diag_bc = np.linalg.norm(verts[b[full]] - verts[cc[full]], axis=1)
    use_ad = diag_ad <= diag_bc
    fa, fb, fc, fd = a[full], b[full], cc[full], dd[full]
    faces.append(np.where(use_ad[:, None], np.stack([fa, fd, fb], 1), np.stack([fa, fc, fb], 1)))
    faces.append(np.where(use_ad[:, None], np.stack([fa, fc, fd], 1), np.stack([fb, fc, fd], 1)))
    # cells with three valid corners (ends of open arcs): one triangle
    tri_sets = [((a, cc, dd), (b < 0)), ((a, cc, b), (dd < 0)), ((a, dd, b), (cc < 0)), ((cc, dd, b), (a < 0))]
    for (x, y, z), missing in tri_sets:
        m = missing & (x >= 0) & (y >= 0) & (z >= 0)
        faces.append(np.stack([x[m], y[m], z[m]], 1))
    faces = np.concatenate(faces)
    # close the top with a fan from the highest closed section to the highest trace point
    highest = int(np.flatnonzero(valid.any(axis=1))[-1])
    if valid[highest].all():
        ring = ids[highest]
        top = max((t[np.argmax(t[:, 1])] for t in traces), key=lambda p: p[1])
        apex = np.array([verts[ring, 0].mean(), top[1], verts[ring, 2].mean()])
        verts = np.concatenate([verts, apex[None]])
        apex_id = len(verts) - 1
        # wound as the grid's triangles below the ring (which use the ring's edges j -> j+1)
        faces = np.concatenate([faces, np.stack([np.roll(ring, -1), ring, np.full(len(ring), apex_id)], 1)])
    tri = verts[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    if np.sum(n * (tri.mean(axis=1) - c)) < 0:
        faces = faces[:, ::-1]
    used = np.unique(faces)
    remap = np.full(len(verts), -1, np.int64)
    remap[used] = np.arange(len(used))
    return verts[used], remap[faces]
