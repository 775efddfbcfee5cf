"""Where the paper's growth rules lose hair: strand lengths, stop reasons, voxel budget and density, per layer.

    python benchmarks/diagnose_growth.py [--graph graphs/seed.json] [--strands 23000] [--cases straight-centre,...]
                                         [--out out/accuracy] [--figures docs/figures] [--json FILE]
                                         [--input NAME=VALUE ...] [--tag NAME]

On the accuracy suite (``benchmarks/accuracy.py``: its cases, synthetic captures and graph
inputs), the graph's ``strands.grow`` node output (unsmoothed) and the flow field it grew in
are taken from the engine (cached runs are reused), and per case this prints markdown tables
and writes figures:

- **lengths**: predicted (the graph's ``strands`` output) against true strand length, per
  layer band (the k-th fifth of each side's own layer range: both number layers by distance
  to the parting), histograms in ``CASE_lengths.png``;
- **stop reasons**, replayed exactly at each grown strand's last point with the growth's own
  candidate set (``nodes/strands/_grow.py``: alphas, steering, ``on_exit``): *reached M*
  (floor(M / step) + 1 points), *no flow* (w = 0 at the tip), *left the volume* (no candidate
  next point lies in the hair volume Omega_1) and *region exhausted* (some candidate lies in
  Omega_1, none in the layer's region Omega_l). Growth is deterministic and marks as used
  exactly the voxels holding points of a layer's strands (roots of follicles that could not
  grow included), so Omega_l = Omega_1 minus the voxels of every point of layers < l. A
  replayed tip where some candidate does lie in Omega_l is counted as a *replay mismatch*
  (0 when the replay is exact). Per layer in ``CASE_stops.png``, with where the tips lie;
- **voxel budget**: Omega_1 voxels each layer takes (count, share) and the share left free
  after it, in ``CASE_budget.png``;
- **density**: points per 2 mm voxel over the true hair region (inside the shell, outside the
  head: ``strand_metrics``' region), std / mean at 2 mm and 6 mm, where the prediction piles
  up (by depth below the hair's outside), a mid-sagittal and a horizontal slice of the
  predicted / true ratio and the histogram of per-voxel counts, in ``CASE_density.png``.

Figure names carry ``--tag`` (default: none for the seed graph with no inputs, else derived
from the inputs), so a contrast run (e.g. ``--input on_exit=pass --input max_length=400``)
does not overwrite the seed figures.
"""

from __future__ import annotations

import argparse
import copy
import json
import pathlib
import sys
import time

import numpy as np

import hairgraph

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import accuracy  # noqa: E402  (the suite's cases and capture graph)

REASONS = ("reached M", "region exhausted", "left the volume", "no flow")
REASON_COLOURS = {"reached M": "#55A868", "region exhausted": "#C44E52", "left the volume": "#4C72B0",
                  "no flow": "#8172B2", "replay mismatch": "#000000"}
BANDS = 5  # layer bands: fifths of the layer range
DEPTH_BANDS_MM = (0.0, 5.0, 10.0, 20.0, np.inf)


# --------------------------------------------------------------------------- running the graph


def _node_of_type(doc: dict, type_name: str) -> str:
    found = [nid for nid, n in doc["nodes"].items() if n.get("type") == type_name]
    if len(found) != 1:
        raise SystemExit(f"error: the graph needs exactly one {type_name!r} node, found {found}")
    return found[0]


def diagnostic_graph(graph_path: pathlib.Path) -> tuple[dict, str]:
    """The graph document with outputs added for the growth node's raw strands (``grown``),
    its flow field (``field``) and follicles (``roots``); and the growth node's id."""
    doc = json.loads(graph_path.read_text())
    doc.pop("$schema", None)
    grow_id = _node_of_type(doc, "strands.grow")
    inputs = doc["nodes"][grow_id]["inputs"]
    doc["outputs"] = {**doc["outputs"], "grown": grow_id, "field": inputs["field"], "roots": inputs["follicles"]}
    return doc, grow_id


def grow_params(doc: dict, grow_id: str, given: dict) -> dict:
    """The growth node's call parameters as the engine resolves them (graph inputs, defaults)."""
    from hairgraph._graph import load_graph
    from hairgraph._run import _resolve, plan

    graph = load_graph(doc)
    order, _ = plan(graph, ["grown"])
    _, params = _resolve(graph, order, given, True, pathlib.Path.cwd())
    return params[grow_id]


# --------------------------------------------------------------------------- strands


def strand_lengths(strands) -> np.ndarray:
    """Polyline length (mm) of every strand (S,)."""
    counts = np.asarray(strands.counts, np.int64)
    pts = np.asarray(strands.points, np.float64)
    seg = np.linalg.norm(pts[1:] - pts[:-1], axis=1) if len(pts) > 1 else np.zeros(0)
    seg = np.append(seg, 0.0)
    seg[np.cumsum(counts) - 1] = 0.0  # no segment from a tip to the next root
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    return np.add.reduceat(seg, starts) if len(counts) else np.zeros(0)


def layer_bands(layers: np.ndarray, bands: int = BANDS) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """Band (0 .. bands - 1) of each layer number: the k-th of ``bands`` equal parts of the
    range 1 .. max(layers); and each band's (first, last) layer."""
    top = max(int(layers.max()), 1)
    edges = np.round(np.linspace(0, top, bands + 1)).astype(int)
    band = np.clip(np.searchsorted(edges, layers, side="left") - 1, 0, bands - 1)
    return band, [(int(edges[b]) + 1, int(edges[b + 1])) for b in range(bands)]


# --------------------------------------------------------------------------- stop reasons


#: ``on_exit`` -> the growth's follow code (grow_layers)
FOLLOW_MODES = {"stop": 0, "follow": 1, "pass": 2}


def _any_candidate_inside(vol, p, w, nrm, table, step, turns, follow: int, follow_mask) -> np.ndarray:
    """Whether any next point the growth would try from p lies where ``vol.state`` has its
    IN_REGION bit: eq 9's alphas, the steering turns, and ``on_exit``'s way on (a step along
    w inside ``follow_mask`` bits for "pass", along N where w is 0, as the growth does;
    anywhere for "follow")."""
    from hairgraph.nodes.strands._grow import _dot, _first_inside, _turned

    none = len(table)
    k, _ = _first_inside(vol, p, w, nrm, table, step)
    hit = k < none
    for turn in turns:
        plus, minus = _turned(w, nrm, turn)
        hit |= _first_inside(vol, p, plus, nrm, table, step)[0] < none
        hit |= _first_inside(vol, p, minus, nrm, table, step)[0] < none
    if follow:
        if follow == 2:
            w = np.where((_dot(w, w) > 0)[:, None], w, nrm)
        ww = _dot(w, w)
        moving = ww > 0
        if follow == 1:
            hit |= moving
        else:
            qf = p + (step / np.sqrt(np.where(moving, ww, 1)))[:, None] * w
            vq = vol.voxel_of(qf)
            hit |= moving & (vq >= 0) & ((vol.state[np.where(vq >= 0, vq, 0)] & follow_mask) != 0)
    return hit


def replay_growth(field, grown, follicles, layer_of_follicle: np.ndarray, params: dict) -> dict:
    """Stop reason of every grown strand and the voxel budget of every layer, replayed
    post hoc (module notes).

    Parameters
    ----------
    field : FlowField
        The field the strands grew in.
    grown : Strands
        The ``strands.grow`` output (unsmoothed), in follicle order.
    follicles : Follicles
        The growth's follicles (those that could not grow are missing from ``grown`` but
        took their root voxel).
    layer_of_follicle : (F,) int
        The layer of each follicle, in ``follicles`` order.
    params : dict
        The growth node's parameters (step, length, alpha_*, steer, on_exit).

    Returns
    -------
    dict
        ``reason`` (S,) index into REASONS (4 = replay mismatch), ``tip`` (S, 3), ``layers``
        (the layer numbers, increasing), per layer ``strands``, ``ungrown``, ``new_voxels``,
        ``reused_voxels`` (hair voxels an earlier layer took that its points pass through),
        ``free_after`` (Omega_1 voxels still free after it), ``points`` (its points in the
        grid) and ``max_points_per_voxel`` (its strands do not see each other, so they can
        share a voxel), ``omega1`` (voxel count) and ``edge``.
    """
    from hairgraph.nodes.strands._grow import (HAIR, IN_REGION, _Volume, alpha_candidates, alpha_table,
                                               steering_turns)

    vol = _Volume(field, params.get("inset", 0.0))
    step = np.float32(params["step"])
    max_steps = int(np.floor(params["length"] / params["step"] + 1e-9))
    table = alpha_table(alpha_candidates(params["alpha_min"], params["alpha_max"], params["alpha_steps"]))
    turns = steering_turns(params["steer"])
    if params["on_exit"] not in FOLLOW_MODES:
        raise SystemExit(f"error: the replay does not know on_exit={params['on_exit']!r}")
    follow = FOLLOW_MODES[params["on_exit"]]
    base = vol.state.copy()  # the region before layer 1 (Omega_1 less any inset band)
    hair = (base & HAIR) != 0
    vol_1 = copy.copy(vol)  # the candidate test against the hair volume Omega_1
    vol_1.state = np.where(hair, base | IN_REGION, base)
    vol.state = base.copy()  # Omega_l, shrinking layer by layer
    counts = np.asarray(grown.counts, np.int64)
    offsets = np.concatenate([[0], np.cumsum(counts)])
    points = np.asarray(grown.points, np.float32)
    layer = np.asarray(grown.layers, np.int64)
    tips = points[offsets[1:] - 1]
    point_layer = np.repeat(layer, counts)
    grown_ids = set(np.asarray(grown.follicle_ids).tolist())
    ids = np.asarray(follicles.ids)
    ungrown = np.array([i not in grown_ids for i in ids.tolist()], bool)
    ungrown_roots = np.asarray(follicles.positions, np.float32)[ungrown]
    ungrown_layer = np.asarray(layer_of_follicle)[ungrown]
    reason = np.full(len(counts), -1, np.int8)
    levels = np.unique(np.concatenate([layer, ungrown_layer]))
    per = {k: [] for k in ("strands", "ungrown", "new_voxels", "reused_voxels", "free_after", "points",
                           "max_points_per_voxel")}
    for level in levels:
        mine = np.flatnonzero(layer == level)
        full = counts[mine] >= max_steps + 1
        reason[mine[full]] = 0
        stopped = mine[~full]
        if len(stopped):
            p = tips[stopped]
            w, nrm = vol.tip_frame(p)
            in_region = _any_candidate_inside(vol, p, w, nrm, table, step, turns, follow, HAIR)
            in_volume = _any_candidate_inside(vol_1, p, w, nrm, table, step, turns, follow, HAIR)
            no_flow = ~(np.einsum("pc,pc->p", w, w) > 0)
            r = np.where(no_flow, 3, np.where(in_volume, 1, 2))
            reason[stopped] = np.where(in_region, 4, r)
        # the voxels this layer takes: every point of its strands, and the roots that could not grow
        v = vol.voxel_of(np.concatenate([points[point_layer == level], ungrown_roots[ungrown_layer == level]]))
        v, per_voxel = np.unique(v[v >= 0], return_counts=True)
        free = (vol.state[v] & IN_REGION) != 0
        per["points"].append(int(per_voxel.sum()))
        per["max_points_per_voxel"].append(int(per_voxel.max()) if len(per_voxel) else 0)
        per["strands"].append(len(mine))
        per["ungrown"].append(int((ungrown_layer == level).sum()))
        per["new_voxels"].append(int(free.sum()))
        per["reused_voxels"].append(int((hair[v] & ~free).sum()))
        vol.state[v] &= ~IN_REGION
        per["free_after"].append(int(((vol.state & IN_REGION) != 0).sum()))
    return {"reason": reason, "tip": tips, "layers": levels, "omega1": int(hair.sum()), "edge": float(field.grid.edge),
            **{k: np.asarray(x, np.int64) for k, x in per.items()}}


# --------------------------------------------------------------------------- density


def density_maps(metrics_details: dict) -> dict:
    """Points per 2 mm voxel of prediction and truth on ``strand_metrics``' region grid."""
    region = metrics_details["region"]
    return {"region": region, "pred": region.counts(metrics_details["pred_samples"].positions),
            "truth": region.counts(metrics_details["truth_samples"].positions)}


def density_by_depth(maps: dict) -> list[dict]:
    """Share of all points (pred, truth) and the pred / truth count ratio per depth band."""
    region = maps["region"]
    inside = region.region
    pred_total = float(maps["pred"][inside].sum())
    truth_total = float(maps["truth"][inside].sum())
    rows = []
    for lo, hi in zip(DEPTH_BANDS_MM[:-1], DEPTH_BANDS_MM[1:]):
        band = inside & (region.depth > lo) & (region.depth <= hi)
        p, t = float(maps["pred"][band].sum()), float(maps["truth"][band].sum())
        rows.append({"depth_mm": [lo, None if np.isinf(hi) else hi], "voxels": int(band.sum()),
                     "pred_share": p / pred_total if pred_total else None,
                     "truth_share": t / truth_total if truth_total else None,
                     "pred_over_truth": p / t if t else None})
    return rows


def pile_up(maps: dict) -> dict:
    """How the predicted points sit against the truth's per voxel of the region: voxels
    where either side is empty, and the share of predicted points in voxels holding more than
    twice the truth's count after scaling the truth to the prediction's total."""
    inside = maps["region"].region
    p = maps["pred"][inside].astype(np.float64)
    t = maps["truth"][inside].astype(np.float64)
    scale = p.sum() / t.sum() if t.sum() else 0.0
    piled = p > 2 * scale * t
    return {"region_voxels": int(inside.sum()),
            "pred_empty": float(np.mean(p == 0)), "truth_empty": float(np.mean(t == 0)),
            "pred_only": float(np.mean((p > 0) & (t == 0))), "truth_only": float(np.mean((t > 0) & (p == 0))),
            "pred_points_piled": float(p[piled].sum() / p.sum()) if p.sum() else None,
            "voxels_piled": float(np.mean(piled & (p > 0))),
            "pred_p99": float(np.percentile(p, 99)), "truth_p99": float(np.percentile(t, 99)),
            "pred_max": int(p.max()), "truth_max": int(t.max())}


# --------------------------------------------------------------------------- figures


def _figure(width: float, height: float):
    from hairgraph.nodes.eval._report import _figure as report_figure
    return report_figure(width, height)


def _save(fig, path: pathlib.Path) -> None:
    from hairgraph.nodes.eval._report import _png
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(_png(fig))


def lengths_figure(case: str, pred_len, pred_band, pred_ranges, truth_len, truth_band, truth_ranges, path) -> None:
    fig = _figure(12, 3.4)
    top = max(float(truth_len.max()), float(pred_len.max())) if len(pred_len) else float(truth_len.max())
    bins = np.linspace(0, top * 1.02 + 1, 41)
    for b in range(BANDS):
        ax = fig.add_subplot(1, BANDS, b + 1)
        ax.hist(truth_len[truth_band == b], bins=bins, color="#999999", alpha=0.8, label="truth")
        ax.hist(pred_len[pred_band == b], bins=bins, color="#C44E52", alpha=0.6, label="predicted")
        ax.set_title(f"layer band {b + 1}/{BANDS}\npred layers {pred_ranges[b][0]}-{pred_ranges[b][1]}, "
                     f"truth {truth_ranges[b][0]}-{truth_ranges[b][1]}", fontsize=8)
        ax.set_xlabel("strand length (mm)", fontsize=8)
        ax.tick_params(labelsize=7)
        if b == 0:
            ax.set_ylabel("strands", fontsize=8)
            ax.legend(fontsize=7)
    fig.suptitle(f"{case}: strand length, predicted against truth, per layer band (near the parting first)",
                 fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def stops_figure(case: str, replay: dict, grown_layers, path) -> None:
    fig = _figure(12, 4.2)
    ax = fig.add_subplot(1, 2, 1)
    levels = replay["layers"]
    names = list(REASONS) + ["replay mismatch"]
    bottom = np.zeros(len(levels))
    for r, name in enumerate(names):
        frac = np.array([np.mean(replay["reason"][grown_layers == lv] == r) if np.any(grown_layers == lv) else 0.0
                         for lv in levels])
        if r == 4 and not frac.any():
            continue
        ax.bar(levels, frac, 1.0, bottom=bottom, color=REASON_COLOURS[name], label=name, linewidth=0)
        bottom += frac
    ax.set_xlabel("layer", fontsize=8)
    ax.set_ylabel("share of the layer's strands", fontsize=8)
    ax.set_ylim(0, 1.12)  # room for the legend above the bars
    ax.set_title("why strands stop, per layer", fontsize=9)
    ax.legend(fontsize=7, loc="upper center", ncol=5, frameon=False)
    ax.tick_params(labelsize=7)
    ax = fig.add_subplot(1, 2, 2)
    tips = replay["tip"]
    rng = np.random.default_rng(0)
    show = rng.permutation(len(tips))[:12000]
    for r, name in enumerate(names):
        sel = show[replay["reason"][show] == r]
        if len(sel):
            ax.scatter(tips[sel, 2], tips[sel, 1], s=1.5, color=REASON_COLOURS[name], label=name, linewidths=0,
                       rasterized=True)
    ax.set_aspect("equal")
    ax.set_xlabel("z (mm, front +)", fontsize=8)
    ax.set_ylabel("y (mm, up)", fontsize=8)
    ax.set_title("where they stop: strand tips, side view (12,000 shown)", fontsize=9)
    ax.tick_params(labelsize=7)
    fig.suptitle(f"{case}: stop reasons", fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def budget_figure(case: str, replay: dict, path) -> None:
    fig = _figure(9, 3.6)
    ax = fig.add_subplot(1, 1, 1)
    levels, omega = replay["layers"], replay["omega1"]
    ax.bar(levels, replay["new_voxels"] / omega, 1.0, color="#4C72B0", label="share of Omega_1 the layer takes")
    if replay["reused_voxels"].any():
        ax.bar(levels, replay["reused_voxels"] / omega, 1.0, bottom=replay["new_voxels"] / omega, color="#DD8452",
               label="share it passes through, taken earlier")
    ax.set_xlabel("layer", fontsize=8)
    ax.set_ylabel("share of Omega_1 per layer", fontsize=8)
    ax.tick_params(labelsize=7)
    twin = ax.twinx()
    twin.plot(levels, replay["free_after"] / omega, color="#C44E52", label="free after the layer")
    twin.set_ylim(0, 1)
    twin.set_ylabel("share of Omega_1 still free", fontsize=8, color="#C44E52")
    twin.tick_params(labelsize=7)
    lines = ax.get_legend_handles_labels()
    more = twin.get_legend_handles_labels()
    ax.legend(lines[0] + more[0], lines[1] + more[1], fontsize=7, loc="upper right")
    ax.set_title(f"{case}: the voxel budget ({omega:,} voxels of 1 mm in Omega_1)", fontsize=10)
    fig.tight_layout()
    _save(fig, path)


def density_figure(case: str, maps: dict, metrics: dict, path) -> None:
    from matplotlib import colormaps
    from matplotlib.colors import ListedColormap

    region = maps["region"]
    pred, truth, inside = maps["pred"].astype(float), maps["truth"].astype(float), region.region
    scale = truth[inside].sum() / pred[inside].sum() if pred[inside].sum() else 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.log2((pred * scale + 0.5) / (truth + 0.5))  # +0.5: empty voxels stay finite
    ratio = np.where(inside, ratio, np.nan)
    fig = _figure(13, 4.8)
    idx = np.argwhere(inside)
    centre = np.round(np.median(idx, axis=0)).astype(int)
    o, e = region.origin, region.edge
    # mid-sagittal (x = centre: z across, y up) and horizontal (y = centre: x across, z up)
    slices = [("mid-sagittal", ratio[centre[0]], 2, 1, f"x = {o[0] + e * centre[0]:.0f} mm"),
              ("horizontal", ratio[:, centre[1], :].T, 0, 2, f"y = {o[1] + e * centre[1]:.0f} mm")]
    cmap = colormaps["RdBu_r"].copy()
    cmap.set_bad((0, 0, 0, 0))  # outside the region: the axes' grey, or the head's darker grey below
    head = np.where(region.head, 1.0, np.nan)
    head_slices = [head[centre[0]], head[:, centre[1], :].T]
    for a, (title, sl, h, v, where) in enumerate(slices):
        ax = fig.add_subplot(1, 3, a + 1)
        m = sl  # rows: the vertical axis
        extent = (o[h] - e / 2, o[h] + e * (m.shape[1] - 0.5), o[v] - e / 2, o[v] + e * (m.shape[0] - 0.5))
        ax.set_facecolor("#d9d9d9")
        ax.imshow(head_slices[a], origin="lower", extent=extent, cmap=ListedColormap(["#8c8c8c"]),
                  interpolation="nearest")
        im = ax.imshow(m, origin="lower", extent=extent, cmap=cmap, vmin=-3, vmax=3, interpolation="nearest")
        ax.set_title(f"{title} slice, {where}", fontsize=9)
        ax.set_xlabel("z (mm)" if a == 0 else "x (mm)", fontsize=8)
        ax.set_ylabel("y (mm)" if a == 0 else "z (mm)", fontsize=8)
        ax.tick_params(labelsize=7)
        fig.colorbar(im, ax=ax, shrink=0.8, label="log2 pred / true (pred scaled to the same total)")
    ax = fig.add_subplot(1, 3, 3)
    top = max(np.percentile(pred[inside], 99.9), np.percentile(truth[inside], 99.9))
    bins = np.arange(0, top + 2) - 0.5 if top < 200 else np.linspace(0, top, 101)
    fine = next(sc for sc in metrics["density"]["scales"] if sc["block"] == 1)
    ax.hist(truth[inside], bins=bins, color="#999999", alpha=0.8, label=f"truth, std/mean {fine['truth_cv']:.2f}")
    ax.hist(pred[inside], bins=bins, color="#C44E52", alpha=0.6, label=f"predicted, std/mean {fine['pred_cv']:.2f}")
    ax.set_yscale("log")
    ax.set_xlabel("points per 2 mm voxel of the true hair region", fontsize=8)
    ax.set_ylabel("voxels", fontsize=8)
    ax.legend(fontsize=7)
    ax.tick_params(labelsize=7)
    fig.suptitle(f"{case}: density per 2 mm voxel, red: more than the truth, blue: less, white: equal or both "
                 f"empty; dark grey: head, light grey: outside the shell", fontsize=9)
    fig.tight_layout()
    _save(fig, path)


# --------------------------------------------------------------------------- tables


def _md(rows: list[list], head: list[str]) -> str:
    return "\n".join(["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
                     + ["| " + " | ".join(str(c) for c in r) + " |" for r in rows])


def _num(x, digits: int = 3) -> str:
    return "-" if x is None else f"{x:.{digits}f}"


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f}%"


def case_summary(case: str, pred, grown, truth, replay: dict, metrics: dict, maps: dict) -> dict:
    pred_len, truth_len = strand_lengths(pred), strand_lengths(truth)
    pred_band, pred_ranges = layer_bands(np.asarray(pred.layers))
    truth_band, truth_ranges = layer_bands(np.asarray(truth.layers))
    grown_band, grown_ranges = layer_bands(np.asarray(grown.layers))
    lengths = []
    for b in range(BANDS):
        p, t = pred_len[pred_band == b], truth_len[truth_band == b]
        lengths.append({"band": b + 1, "pred_layers": pred_ranges[b], "truth_layers": truth_ranges[b],
                        "pred_strands": int(len(p)), "truth_strands": int(len(t)),
                        "pred_median": float(np.median(p)) if len(p) else None,
                        "pred_mean": float(p.mean()) if len(p) else None,
                        "truth_median": float(np.median(t)) if len(t) else None,
                        "truth_mean": float(t.mean()) if len(t) else None})
    stops = []
    for b in range(BANDS):
        r = replay["reason"][grown_band == b]
        lo, hi = grown_ranges[b]
        ungrown = int(replay["ungrown"][(replay["layers"] >= lo) & (replay["layers"] <= hi)].sum())
        stops.append({"band": b + 1, "layers": grown_ranges[b], "strands": int(len(r)), "ungrown": ungrown,
                      **{name: int(np.sum(r == i)) for i, name in enumerate(REASONS)},
                      "replay mismatch": int(np.sum(r == 4))})
    per_layer_exhausted = np.array([np.mean(replay["reason"][np.asarray(grown.layers) == lv] == 1)
                                    if np.any(np.asarray(grown.layers) == lv) else 0.0 for lv in replay["layers"]])
    omega = replay["omega1"]
    budget = {"omega1_voxels": omega, "layers": int(len(replay["layers"])),
              # a 1-step strand takes about one voxel per step: exclusive voxels cap the total length
              "capacity_over_truth_length": float(omega * replay["edge"] / truth_len.sum()),
              "layers_mostly_exhausted": int(np.sum(per_layer_exhausted > 0.5)),
              "first_layer_mostly_exhausted": (int(replay["layers"][np.argmax(per_layer_exhausted > 0.5)])
                                               if np.any(per_layer_exhausted > 0.5) else None),
              "free_after_last": float(replay["free_after"][-1] / omega),
              "points_per_voxel_taken": float(replay["points"].sum() / max(replay["new_voxels"].sum(), 1)),
              "max_points_per_voxel": int(replay["max_points_per_voxel"].max()),
              "per_layer": [{"layer": int(lv), "strands": int(s), "ungrown": int(u), "new_voxels": int(n),
                             "share": float(n / omega), "reused_voxels": int(ru), "free_after": float(f / omega),
                             "region_exhausted_share": float(x), "points": int(pt), "max_points_per_voxel": int(mx)}
                            for lv, s, u, n, ru, f, x, pt, mx in zip(
                                replay["layers"], replay["strands"], replay["ungrown"], replay["new_voxels"],
                                replay["reused_voxels"], replay["free_after"], per_layer_exhausted, replay["points"],
                                replay["max_points_per_voxel"])]}
    scales = {f"{sc['voxel_mm']:g}mm": {k: sc[k] for k in ("pred_cv", "truth_cv", "ratio", "pred_interior_cv",
                                                           "truth_interior_cv", "interior_ratio")}
              for sc in metrics["density"]["scales"]}
    return {"case": case, "pred_total_length": float(pred_len.sum()), "truth_total_length": float(truth_len.sum()),
            "pred_strands": len(pred), "truth_strands": len(truth),
            "length_median": {"pred": float(np.median(pred_len)), "truth": float(np.median(truth_len))},
            "lengths": lengths, "stops": stops, "budget": budget,
            "density": {"scales": scales, "by_depth": density_by_depth(maps), "pile_up": pile_up(maps)},
            "f1_signed_3mm30": metrics["thresholds"][1]["signed"]["f1"],
            "f1_signed_4mm40": metrics["thresholds"][2]["signed"]["f1"]}


def print_summary(s: dict) -> None:
    print(f"\n## {s['case']}\n")
    print(f"{s['pred_strands']} predicted strands against {s['truth_strands']} true; total length "
          f"{s['pred_total_length'] / 1e3:.0f} m against {s['truth_total_length'] / 1e3:.0f} m "
          f"(ratio {s['pred_total_length'] / s['truth_total_length']:.2f}); median length "
          f"{s['length_median']['pred']:.0f} mm against {s['length_median']['truth']:.0f} mm; "
          f"F1 signed 3 mm / 30 deg {s['f1_signed_3mm30']:.3f}.\n")
    print(_md([[f"{r['band']} ({r['pred_layers'][0]}-{r['pred_layers'][1]} / {r['truth_layers'][0]}-"
                f"{r['truth_layers'][1]})", r["pred_strands"],
                *(f"{r[k]:.0f}" if r[k] is not None else "-" for k in ("pred_median", "pred_mean")),
                *(f"{r[k]:.0f}" if r[k] is not None else "-" for k in ("truth_median", "truth_mean")),
                f"{r['pred_median'] / r['truth_median']:.2f}" if r["pred_median"] and r["truth_median"] else "-"]
               for r in s["lengths"]],
              ["layer band (pred / truth layers)", "pred strands", "pred median mm", "pred mean mm",
               "truth median mm", "truth mean mm", "median pred / truth"]))
    print()
    print(_md([[f"{r['band']} ({r['layers'][0]}-{r['layers'][1]})", r["strands"],
                *(f"{r[name]} ({_pct(r[name] / r['strands'] if r['strands'] else None)})" for name in REASONS),
                r["replay mismatch"], r["ungrown"]] for r in s["stops"]],
              ["layer band", "strands", *REASONS, "replay mismatch", "follicles that did not grow"]))
    b = s["budget"]
    print(f"\nOmega_1: {b['omega1_voxels']:,} voxels (x edge / true total length: "
          f"{b['capacity_over_truth_length']:.2f}); {b['layers']} layers; free after the last layer "
          f"{_pct(b['free_after_last'])}; layers where most strands stop at an exhausted region: "
          f"{b['layers_mostly_exhausted']} (from layer {b['first_layer_mostly_exhausted']}); points per voxel taken "
          f"{b['points_per_voxel_taken']:.2f}, at most {b['max_points_per_voxel']} in one 1 mm voxel (one layer)\n")
    pl = b["per_layer"]
    picks = sorted({0, 1, 2, 4, 9, 19, 29, 39, 49, 59, 69, 79, len(pl) - 1} & set(range(len(pl))))
    print(_md([[p["layer"], p["strands"], f"{p['new_voxels']:,}", _pct(p["share"]), f"{p['reused_voxels']:,}",
                _pct(p["free_after"]), _pct(p["region_exhausted_share"]), p["max_points_per_voxel"]]
               for p in (pl[i] for i in picks)],
              ["layer", "strands", "Omega_1 voxels taken", "share", "taken earlier, passed through", "free after",
               "strands stopping: region exhausted", "most points in one voxel"]))
    d = s["density"]
    print()
    print(_md([[k, *(_num(v[x]) for x in ("pred_cv", "truth_cv", "ratio", "pred_interior_cv", "truth_interior_cv",
                                          "interior_ratio"))] for k, v in d["scales"].items()],
              ["voxel", "pred std/mean", "truth std/mean", "pred / truth", "interior pred", "interior truth",
               "interior pred / truth"]))
    print()
    print(_md([[f"{r['depth_mm'][0]:g}-{r['depth_mm'][1]:g}" if r["depth_mm"][1] else f"> {r['depth_mm'][0]:g}",
                f"{r['voxels']:,}", _pct(r["pred_share"]), _pct(r["truth_share"]),
                f"{r['pred_over_truth']:.2f}" if r["pred_over_truth"] is not None else "-"] for r in d["by_depth"]],
              ["depth below the hair's outside (mm)", "2 mm voxels", "pred points", "truth points",
               "pred / truth points"]))
    pu = d["pile_up"]
    print(f"\nper 2 mm voxel of the true region ({pu['region_voxels']:,}): empty in the prediction "
          f"{_pct(pu['pred_empty'])} (truth {_pct(pu['truth_empty'])}); truth but no prediction "
          f"{_pct(pu['truth_only'])}; prediction but no truth {_pct(pu['pred_only'])}; predicted points in voxels "
          f"with more than twice the (scaled) truth: {_pct(pu['pred_points_piled'])}; 99th percentile points per "
          f"voxel pred {pu['pred_p99']:.0f} / truth {pu['truth_p99']:.0f}, max {pu['pred_max']} / {pu['truth_max']}")


# --------------------------------------------------------------------------- main


def run_case(name: str, args, doc: dict, grow_id: str, given: dict, figures: pathlib.Path | None, tag: str,
             log) -> dict:
    from hairgraph.nodes.capture import load_capture
    from hairgraph.nodes.eval import strand_metrics
    from hairgraph.nodes.follicles._layers import assign_layers, layer_count

    head_params, groom_params = accuracy.CASES[name]
    width, height = (2592, 1944) if args.paper_size else (1296, 972)
    case_dir = pathlib.Path(args.out) / name
    t0 = time.perf_counter()
    synth = hairgraph.execute(accuracy.synthetic_graph(head_params, groom_params, strands=args.strands, width=width,
                                                       height=height, seed=args.seed), out_dir=case_dir)
    truth = synth.outputs["truth"]
    inputs = {**given, "capture": str(case_dir / "capture"), "strands": str(args.strands)}
    recon = hairgraph.execute(doc, inputs=inputs, out_dir=case_dir / "reconstruction",
                              outputs=["strands", "grown", "field", "roots"], inputs_from_text=True)
    t1 = time.perf_counter()
    pred, grown, field, roots = (recon.outputs[k] for k in ("strands", "grown", "field", "roots"))
    params = grow_params(doc, grow_id, inputs)
    if params["layers"] == "follicles":
        layer_of = np.asarray(roots.layers, np.int64)
    else:
        count = layer_count(field.grid) if params["layers"] == "auto" else int(params["layers"])
        layer_of = assign_layers(np.asarray(roots.distance, np.float64), count)
    replay = replay_growth(field, grown, roots, layer_of, params)
    t2 = time.perf_counter()
    capture = load_capture(case_dir / "capture")
    details: dict = {}
    metrics = strand_metrics(pred, truth, head=capture.head, shell=capture.shell, details=details)
    maps = density_maps(details)
    t3 = time.perf_counter()
    log(f"{name}: graphs {t1 - t0:.0f} s, replay {t2 - t1:.0f} s, metrics {t3 - t2:.0f} s")
    summary = case_summary(name, pred, grown, truth, replay, metrics, maps)
    summary["grow_params"] = {k: (list(v) if isinstance(v, tuple) else v) for k, v in params.items()
                              if k in ("step", "length", "alpha_min", "alpha_max", "alpha_steps", "steer", "on_exit")}
    if figures is not None:
        stem = f"{name}{tag}"
        pred_band, pred_ranges = layer_bands(np.asarray(pred.layers))
        truth_band, truth_ranges = layer_bands(np.asarray(truth.layers))
        lengths_figure(name + tag, strand_lengths(pred), pred_band, pred_ranges, strand_lengths(truth), truth_band,
                       truth_ranges, figures / f"{stem}_lengths.png")
        stops_figure(name + tag, replay, np.asarray(grown.layers), figures / f"{stem}_stops.png")
        budget_figure(name + tag, replay, figures / f"{stem}_budget.png")
        density_figure(name + tag, maps, metrics, figures / f"{stem}_density.png")
    return summary


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--graph", default=str(accuracy.SEED_GRAPH), help="the reconstruction graph (graphs/seed.json)")
    ap.add_argument("--strands", type=int, default=23_000, help="strands per case (23000, as the paper)")
    ap.add_argument("--paper-size", action="store_true", help="photographs of 2592 x 1944 (default 1296 x 972)")
    ap.add_argument("--cases", default=",".join(accuracy.CASES),
                    help=f"comma-separated subset of {', '.join(accuracy.CASES)}")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="out/accuracy", help="where captures and reconstructions go (as accuracy.py)")
    ap.add_argument("--figures", default=str(ROOT / "docs" / "figures"), help="where PNGs go ('' for none)")
    ap.add_argument("--tag", help="suffix of the figure names (default: from --graph and --input)")
    ap.add_argument("--json", help="write every case's diagnosis to this JSON file")
    ap.add_argument("--input", action="append", default=[], metavar="NAME=VALUE",
                    help="an input of the graph, e.g. on_exit=pass or max_length=400 (repeatable)")
    args = ap.parse_args(argv)
    given = accuracy.parse_assignments(args.input, "--input")
    if given is None:
        return 2
    hairgraph.load_plugins()
    names = [c.strip() for c in args.cases.split(",") if c.strip()]
    unknown = [c for c in names if c not in accuracy.CASES]
    if unknown:
        print(f"error: unknown cases {unknown}; known: {list(accuracy.CASES)}", file=sys.stderr)
        return 2
    graph = pathlib.Path(args.graph).resolve()
    doc, grow_id = diagnostic_graph(graph)
    if args.tag is not None:
        tag = f"_{args.tag}" if args.tag else ""
    else:
        parts = ([] if graph == accuracy.SEED_GRAPH.resolve() else [graph.stem])
        parts += [f"{k}-{v}".replace("[", "").replace("]", "").replace(",", "-").replace(" ", "")
                  for k, v in given.items()]
        tag = "".join(f"_{p}" for p in parts)
    figures = pathlib.Path(args.figures) if args.figures else None
    results = {}
    shown = graph.relative_to(ROOT) if graph.is_relative_to(ROOT) else graph
    print(f"# Growth diagnosis: {shown}{''.join(f', {k}={v}' for k, v in given.items())}, "
          f"{args.strands} strands per case")
    for name in names:
        results[name] = run_case(name, args, doc, grow_id, given, figures, tag,
                                 log=lambda m: print(m, file=sys.stderr, flush=True))
        print_summary(results[name])
        sys.stdout.flush()
        if args.json:
            pathlib.Path(args.json).parent.mkdir(parents=True, exist_ok=True)
            pathlib.Path(args.json).write_text(json.dumps(results, indent=2, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
