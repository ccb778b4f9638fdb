"""Benchmark sweeps that reproduce the paper's experiments (``robot-ipp bench ...``).

A sweep is a list of *cells* (one planner run on one configuration with one seed). Cells run in
parallel (``runner``), each finished cell is written to its own JSON file at once, and a rerun
reads finished cells back instead of recomputing them, so an interrupted sweep resumes.
"""
