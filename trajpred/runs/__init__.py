"""One run directory and the tools that work on it after training.

A run directory (Hydra's output dir of ``python run.py``) holds ``config.yaml``
(the resolved config), ``checkpoints/``, ``logs/`` and ``metrics.json``, the
:class:`~trajpred.runs.record.RunRecord` every report and sweep reads.

* :mod:`~trajpred.runs.record`: the record's schema, its one writer and reader;
* :mod:`~trajpred.runs.load`: a finished run rebuilt from its config and checkpoint (targets checked);
* :mod:`~trajpred.runs.rescore`, :mod:`~trajpred.runs.export`, :mod:`~trajpred.runs.plot`: the commands.
"""
