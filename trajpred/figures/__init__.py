"""Figures a researcher reaches for, drawn headless with matplotlib's Agg canvas.

- :mod:`~trajpred.figures.scene`: test scenes with 2σ ellipses, lateral zoom
  for highway scenes, several models side by side;
- :mod:`~trajpred.figures.controls`: inferred controls beside the predicted
  acceleration;
- :mod:`~trajpred.figures.dynamics`: learned matrices as heat maps and the
  eigenvalues of each discrete step against the unit circle;
- :mod:`~trajpred.figures.curves`: per-epoch training curves of a run or a sweep;
- :mod:`~trajpred.figures.bars`: a Table 1 / Table 2 as grouped bars.

:func:`~trajpred.figures.output.save_figure` writes each as PNG (screens)
and PDF (papers), atomically. ``python -m trajpred.runs.plot RUN`` draws all that
apply to a run.
"""
