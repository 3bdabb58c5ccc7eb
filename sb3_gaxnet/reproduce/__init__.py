"""Reproducing the paper's evaluation: ``python -m sb3_gaxnet.reproduce`` (``make reproduce``), and the same
benchmark on any task of :mod:`sb3_gaxnet.tasks` (``--env``; :mod:`~sb3_gaxnet.reproduce.cooperative`).

One job per module:

* :mod:`~sb3_gaxnet.reproduce.cli`: the command line and the worker processes;
* :mod:`~sb3_gaxnet.reproduce.cooperative`: the same command with MPE's defaults;
* :mod:`~sb3_gaxnet.reproduce.learners`: the learners, and how each is built on a task;
* :mod:`~sb3_gaxnet.reproduce.runs`: one run (train, evaluate, checkpoint) and its provenance;
* :mod:`~sb3_gaxnet.reproduce.statistics`: interquartile means and bootstrap intervals over seeds, time to target;
* :mod:`~sb3_gaxnet.reproduce.reports`: the results tables and the comparison with the paper;
* :mod:`~sb3_gaxnet.reproduce.figures`: learning curves, trajectories, per-slot URLLC, attention graphs.
"""
