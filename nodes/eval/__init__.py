"""Evaluation: strand accuracy against ground truth (contracts.md, "Strand accuracy metrics") and
photo consistency against the capture alone ("Photo consistency metrics"), with reports.

Plain functions: :func:`strand_metrics` (the numbers, a JSON-ready dict),
:func:`sample_strands`, :func:`report_files` (HTML page, figures, JSON), :func:`metrics_table`;
:func:`photo_metrics` (the groom rendered through every camera against the photographs),
:func:`photo_pictures`, :func:`photo_report_files`, :func:`photo_table`; :func:`degrade`
(deliberately degraded grooms, :data:`DEGRADATIONS`, for calibration); :func:`colour_metrics`
(Delta E 2000 between predicted and true strand colours at matched points).
Nodes: ``eval.strands``, ``eval.photos``. Command: ``hairgraph eval GROOM [GT] [--capture DIR]
[--json FILE] [--report DIR]`` (``_cli.register_command``, entry point group
``hairgraph.commands``).
"""

from ._colour import COLOUR_FORMAT, colour_metrics, linear_to_lab
from ._degrade import DEGRADATIONS, degrade
from ._metrics import DEFAULT_THRESHOLDS, match_samples, sample_strands, strand_metrics
from ._nodes import EvalOutputs, PhotoOutputs, photos, strands
from ._photo_report import photo_pictures, photo_report_files, photo_table
from ._photos import PHOTOS_FORMAT, PhotoSettings, photo_metrics
from ._report import report_files
from ._table import metrics_table, suite_table

__all__ = ["DEFAULT_THRESHOLDS", "sample_strands", "match_samples", "strand_metrics", "report_files",
           "metrics_table", "suite_table", "EvalOutputs", "strands", "PHOTOS_FORMAT", "PhotoSettings",
           "photo_metrics", "photo_pictures", "photo_report_files", "photo_table", "PhotoOutputs", "photos",
           "DEGRADATIONS", "degrade", "COLOUR_FORMAT", "colour_metrics", "linear_to_lab"]
