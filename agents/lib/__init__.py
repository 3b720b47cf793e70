"""The library of ``agents/``: what its scripts share (scripts import it and ``lce_jump_env``,
never each other).

The controllers and their protocol are in the installed package (:mod:`lce_jump_env.control`).

Running and judging them:

- :mod:`agents.lib.episodes`: episodes of any policy on the vector env (equal to one env per
  seed); :mod:`agents.lib.metrics`, :mod:`agents.lib.stats`: episode metrics, confidence
  intervals and paired tests;
- :mod:`agents.lib.registry`: the benchmark's cases, conditions and controllers (the one table
  that maps a controller name to its construction:
  :data:`agents.lib.registry.CONTROLLER_BUILDERS`);
  :mod:`agents.lib.report`: its statistics of a cell, tables, goals and figures.

Training:

- :mod:`agents.lib.training`: the runner of ``python -m agents.train`` (``agents.tune`` runs it
  per trial); :mod:`agents.lib.config`: typed RL Zoo style configs; :mod:`agents.lib.callbacks`:
  chaos metrics in TensorBoard; :mod:`lce_jump_env.control.features`: orbit-deviation observations;
  :mod:`lce_jump_env.control.normalizer`: ``VecNormalize`` statistics as data; :mod:`agents.lib.runlock`:
  one training per run folder; :mod:`agents.lib.starts`: start states of the reverse curriculum;
- :mod:`agents.lib.provenance`, :mod:`agents.lib.settings`: the provenance of a run folder,
  settings dataclasses from a dict, run folders of the round-based trainers.
"""
