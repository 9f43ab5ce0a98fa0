"""Evaluation of missions against the ground truth (§3.6): similarity and coverage reports
(similarity, coverage), density, per-object pose error by ICP (pose_error, registration),
shifted-object classification, localisation error, the registered-cloud readers (cloud_io)
and `ess evaluate` itself (evaluate, report, figures)."""

from ess.evaluation.coverage import CoverageRow, append_row, plot_coverage, read_rows
from ess.evaluation.similarity import Comparison, compare, compare_points

__all__ = ["Comparison", "CoverageRow", "append_row", "compare", "compare_points",
           "plot_coverage", "read_rows"]
