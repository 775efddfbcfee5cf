"""Strand accuracy against ground truth (contracts.md, "Strand accuracy metrics") and a report.

Plain functions: :func:`strand_metrics` (the numbers, a JSON-ready dict),
:func:`sample_strands`, :func:`report_files` (HTML page, figures, JSON), :func:`metrics_table`.
Node: ``eval.strands``. Command: ``hairgraph eval PRED GT [--json FILE] [--report DIR]``
(``_cli.register_command``, entry point group ``hairgraph.commands``).
"""

from ._metrics import DEFAULT_THRESHOLDS, match_samples, sample_strands, strand_metrics
from ._nodes import EvalOutputs, strands
from ._report import report_files
from ._table import metrics_table, suite_table

__all__ = ["DEFAULT_THRESHOLDS", "sample_strands", "match_samples", "strand_metrics", "report_files",
           "metrics_table", "suite_table", "EvalOutputs", "strands"]
