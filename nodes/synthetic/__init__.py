"""Synthetic data with exact ground truth: a procedural head, hairstyles grown on it, and
captures of them (the paper's five photographs, shell, traces, landmarks, masks, USD truth).

Nodes: ``synthetic.head``, ``synthetic.groom``, ``synthetic.capture``.
Plain functions: :func:`build_head`, :func:`grow_groom`, :func:`hair_shell`,
:func:`shell_traces`, :func:`five_cameras`, :func:`rig_cameras`, :func:`truth_follicles`.
"""

from ._groom import grow_groom
from ._head import build_head
from ._capture import EXTRA_VIEWS, five_cameras, rig_cameras, truth_follicles
from ._nodes import GroomOutputs, HeadOutputs, SyntheticCaptureOutputs, capture, groom, head
from ._shell import hair_shell, shell_traces

__all__ = ["head", "groom", "capture", "HeadOutputs", "GroomOutputs", "SyntheticCaptureOutputs",
           "build_head", "grow_groom", "hair_shell", "shell_traces", "five_cameras", "rig_cameras", "EXTRA_VIEWS", "truth_follicles"]
