"""Validation: the paper's equations checked against renders, and the scoring of results
against rendered ground truth.

* :mod:`~eri3d.validate.checks` -- one module per named check (``eri3d validate``), each
  returning a :class:`~eri3d.validate.checks.CheckResult` (criteria, info lines, figures,
  :class:`~eri3d.validate.checks.Plot` data), Blender's Cycles among them
  (:mod:`~eri3d.validate.checks.blender`);
* :mod:`~eri3d.validate.analytic` -- closed-form Lambert scenes (tilted plane, sphere);
* :mod:`~eri3d.validate.shadows` -- exact Lambert renders with ray-cast self-shadowing;
* :mod:`~eri3d.validate.reference` -- Mitsuba 3 as an independent renderer (optional extra);
* :mod:`~eri3d.validate.report` -- the table, JSON and PNG plots of the checks;
* :mod:`~eri3d.validate.groundtruth`, :mod:`~eri3d.validate.scoring`,
  :mod:`~eri3d.validate.texture_space` -- rendered ground truth and its scores.
"""

from .scoring import CaseScores, compare_to_truth

__all__ = ["CaseScores", "compare_to_truth"]
