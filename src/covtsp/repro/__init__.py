"""Reproduction of the paper's evaluation (Fig. 6, Figs. 8-11, Tables 1-4).

The experiment definitions live here so that ``covtsp repro ...`` works from a plain
``pip install .``; ``paper_repro/`` in the repository holds the committed results and
the report. Every experiment runs on the compare executors and is stored in the
compare SQLite store under its own ``experiment`` name, so a killed run resumes.
"""
