"""Studies: experiment specs (runs and tables), their orchestration and their report.

``spec`` reads a study YAML, ``runner`` trains what is missing and tests every run through
the engine's library API (``engine.api``; side by side with ``parallel``, or as SLURM jobs with
``slurm``), ``report`` turns the results into the paper's
tables with bootstrap intervals, the paper's numbers beside them and a static HTML page.
"""
