"""Validation: the paper's equations checked against renders, and the scoring of results
against rendered ground truth."""

from .scoring import CaseScores, compare_to_truth

__all__ = ["CaseScores", "compare_to_truth"]
