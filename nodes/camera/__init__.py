"""Cameras: placing them (:func:`look_at`) and solving their pose from landmarks
(:func:`solve_pnp`; the node ``camera.solve_pnp`` is :func:`solve_pnp_node`). The camera
type itself is :class:`hairgraph.nodes.types.Camera` (OpenCV convention, contracts.md)."""

from ._lookat import intrinsics, look_at, shrunk_camera
from ._nodes import PnPOutputs
from ._nodes import solve_pnp as solve_pnp_node
from ._pnp import reprojection_rms, solve_pnp

__all__ = ["look_at", "intrinsics", "shrunk_camera", "solve_pnp", "reprojection_rms", "PnPOutputs", "solve_pnp_node"]
