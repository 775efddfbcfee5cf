"""Benchmark: the hair region of a 250 x 300 x 300 mm box at 1 mm (22.5 M voxels).

The shell is an ellipsoid filling the box (82k triangles), the head an ellipsoid inside it
(20k triangles). Prints the median of several runs of ``voxelize_solid`` (one mesh) and of
``voxels.hair_region`` with both normal modes. Run: ``python benchmarks/bench_voxels.py``.
"""

from __future__ import annotations

import statistics
import time

import numpy as np
import pymeshlab

from hairgraph.nodes.mesh import mesh_from_arrays
from hairgraph.nodes.types import VOXEL_HAIR
from hairgraph.nodes.voxels import hair_region, voxelize_solid


def ellipsoid(radii, center, subdiv):
    ms = pymeshlab.MeshSet()
    ms.create_sphere(radius=1.0, subdiv=subdiv)
    m = ms.current_mesh()
    return mesh_from_arrays(m.vertex_matrix() * np.asarray(radii) + np.asarray(center), m.face_matrix())


def median_time(fn, repeats):
    """Median wall time and median CPU time of this process (the latter is what the code
    costs when other jobs share the cores)."""
    wall, cpu = [], []
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        result = fn()
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return (statistics.median(wall), statistics.median(cpu)), result


def main(repeats: int = 5) -> None:
    margin, edge = 2, 1.0
    size = np.array([250.0, 300.0, 300.0]) - 2 * margin * edge  # grid = box with its margin
    shell = ellipsoid(size / 2, (0.0, 0.0, 0.0), 6)
    head = ellipsoid((75.0, 105.0, 95.0), (0.0, -35.0, 5.0), 5)
    t_vox, solid = median_time(lambda: voxelize_solid(shell, -size / 2, edge, (250, 300, 300)), repeats)
    t_center, grid = median_time(lambda: hair_region(head, shell, edge=edge, margin=margin), repeats)
    t_dist, _ = median_time(lambda: hair_region(head, shell, edge=edge, margin=margin, normals="distance"),
                            max(1, repeats // 2))
    hair = int(((grid.labels & VOXEL_HAIR) != 0).sum())
    print(f"grid {grid.shape} = {np.prod(grid.shape) / 1e6:.1f} M voxels of {edge} mm; "
          f"shell {len(shell.faces)} triangles, head {len(head.faces)}; {hair / 1e6:.2f} M hair voxels")
    print(f"voxelize_solid (shell only):            median {t_vox[0]:.3f} s wall, {t_vox[1]:.3f} s CPU")
    print(f"voxels.hair_region normals='center':    median {t_center[0]:.3f} s wall, {t_center[1]:.3f} s CPU")
    print(f"voxels.hair_region normals='distance':  median {t_dist[0]:.3f} s wall, {t_dist[1]:.3f} s CPU "
          f"({t_dist[0] / t_center[0]:.2f}x 'center')")


if __name__ == "__main__":
    main()
