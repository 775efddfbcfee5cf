"""Synthetic data with exact ground truth: a procedural head, hairstyles grown on it, and
captures of them (the paper's five photographs, shell, traces, landmarks, masks, USD truth).

Nodes: ``synthetic.head``, ``synthetic.groom``, ``synthetic.capture``.
Plain functions: :func:`build_head`, :func:`grow_groom`, :func:`hair_shell`,
:func:`shell_traces`, :func:`five_cameras`.
"""

from ._groom import grow_groom
from ._head import build_head
from ._nodes import GroomOutputs, HeadOutputs, groom, head


__all__ = ["head", "groom", "HeadOutputs", "GroomOutputs",
           "build_head", "grow_groom"]
