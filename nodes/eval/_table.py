"""Plain-text tables of evaluation metrics (for the CLI and the accuracy benchmark)."""

from __future__ import annotations

__all__ = ["metrics_table", "suite_table", "density_scale"]


def _f(v) -> str:
    return "    -" if v is None else f"{v:5.3f}"


def density_scale(metrics: dict, voxel_mm: float) -> dict | None:
    """The ``density.scales`` entry of ``metrics`` for blocks of ``voxel_mm`` (None if absent)."""
    for sc in (metrics.get("density") or {}).get("scales") or []:
        if abs(sc["voxel_mm"] - voxel_mm) < 1e-9:
            return sc
    return None


def metrics_table(metrics: dict) -> str:
    """Precision / recall / F1 / consistency per threshold, signed and unsigned, and the
    region metrics, as aligned text."""
    lines = [f"pred {metrics['pred']['strands']} strands ({metrics['pred']['points']} points), "
             f"truth {metrics['truth']['strands']} strands ({metrics['truth']['points']} points), "
             f"segments {metrics['segment_length_mm']:g} mm",
             "threshold      |  signed  P     R     F1    cons. | unsigned P     R     F1    cons.",
             "---------------+------------------------------------+-----------------------------------"]
    for r in metrics["thresholds"]:
        s, u = r["signed"], r["unsigned"]
        lines.append(f"{r['distance_mm']:>3g} mm {r['angle_deg']:>3g} deg  |  "
                     + " ".join(_f(s[k]) for k in ("precision", "recall", "f1", "consistency"))
                     + "  |  " + " ".join(_f(u[k]) for k in ("precision", "recall", "f1", "consistency")))
    so = metrics.get("surface_orientation")
    if so:
        lines.append(f"surface orientation error (outer {so['depth_mm']:g} mm): signed median "
                     f"{_f(so['signed']['median_deg'])} deg, p90 {_f(so['signed']['p90_deg'])} deg; unsigned median "
                     f"{_f(so['unsigned']['median_deg'])} deg, p90 {_f(so['unsigned']['p90_deg'])} deg "
                     f"(matched {_f(so['matched_fraction'])})")
    de = metrics.get("density")
    if de:
        for sc in de.get("scales") or [de]:  # metrics of format /1 have the block size of the top level only
            lines.append(f"density std/mean ({sc['voxel_mm']:g} mm voxels, region from {de['region']}): "
                         f"pred {_f(sc['pred_cv'])} (truth {_f(sc['truth_cv'])}, ratio {_f(sc.get('ratio'))}); "
                         f"interior pred {_f(sc['pred_interior_cv'])} (truth {_f(sc['truth_interior_cv'])})")
    co = metrics.get("coverage")
    if co:
        lines.append(f"coverage ({co['voxel_mm']:g} mm voxels): pred {_f(co['pred'])} (truth {_f(co['truth'])})")
    for key, label in (("inside_head", "points inside the head"), ("outside_shell", "points outside the shell")):
        if metrics.get(key):
            lines.append(f"{label}: {metrics[key]['points']} ({100 * metrics[key]['fraction']:.2f} %)")
    return "\n".join(lines)


def suite_table(results: dict[str, dict], *, threshold: int = 1) -> str:
    """One row per case: F1 signed / unsigned at every threshold, consistency, surface error,
    density std / mean at 2 mm (with pred / truth) and 6 mm, coverage."""
    names = list(results)
    first = results[names[0]]
    heads = [f"{r['distance_mm']:g}mm/{r['angle_deg']:g}°" for r in first["thresholds"]]
    lines = ["| case | " + " | ".join(f"F1 {h} s/u" for h in heads)
             + " | consistency s | surface err. median/p90 (deg, unsigned) | density CV 2mm pred/truth (ratio)"
             " | density CV 6mm pred/truth | coverage |",
             "|---" * (len(heads) + 6) + "|"]
    for name in names:
        m = results[name]
        cells = [f"{_f(r['signed']['f1']).strip()} / {_f(r['unsigned']['f1']).strip()}" for r in m["thresholds"]]
        cons = _f(m["thresholds"][threshold]["signed"]["consistency"]).strip()
        so = m.get("surface_orientation") or {}
        su = so.get("unsigned", {})
        de = m.get("density") or {}
        co = m.get("coverage") or {}
        fine = density_scale(m, 2.0) or {}
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {cons} | "
                     f"{_f(su.get('median_deg')).strip()} / {_f(su.get('p90_deg')).strip()} | "
                     f"{_f(fine.get('pred_cv')).strip()} / {_f(fine.get('truth_cv')).strip()}"
                     f" ({_f(fine.get('ratio')).strip()}) | "
                     f"{_f(de.get('pred_cv')).strip()} / {_f(de.get('truth_cv')).strip()} | "
                     f"{_f(co.get('pred')).strip()} |")
    return "\n".join(lines)
