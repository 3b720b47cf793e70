"""The library of ``agents/``: what its scripts share (scripts import it and ``lce_jump_env``,
never each other).

Controllers and their protocol:

- :mod:`agents.lib.policies`: the policy protocol every controller is run through
  (``reset``/``act``, ``batch(n)`` -> ``reset(seeds)``/``act_batch``), the loader of every
  shipped controller (``agents.load_policy``), the SB3 adapter;
- :mod:`agents.lib.controllers`: the classical controllers (constant, random, delayed
  feedback, return-map and full-section-map OGY) and ``rollout``;
- :mod:`agents.lib.mpc`: the model-predictive planner (``MPCController``, ``expert_for``,
  ``PERIODIC_TARGET``, ``PhiObserver``);
- :mod:`agents.lib.lookahead`: the one-beat model and the one-step lookahead controller of a
  fitted value (:mod:`agents.fvi` trains it);
- :mod:`agents.lib.qpolicy`: the features and the exact one-beat transitions of a fitted Q
  (:mod:`agents.fqi` trains it; its policy is ``agents.lib.policies.QPolicy``);
- :mod:`agents.lib.beattable`: a table of the beat (exact successors and Jacobians) and the
  lookahead through it (:mod:`agents.tabulate` builds it; its policy is
  ``agents.lib.policies.TablePolicy``);
- :mod:`agents.lib.section`, :mod:`agents.lib.lqr`, :mod:`agents.lib.batch`,
  :mod:`agents.lib.mlp`: the section map's linear model, the discrete LQR, the batch
  adapter, the batch-invariant MLP forward pass.

Running and judging them:

- :mod:`agents.lib.episodes`: episodes of any policy on the vector env (equal to one env per
  seed); :mod:`agents.lib.metrics`, :mod:`agents.lib.stats`: episode metrics, confidence
  intervals and paired tests;
- :mod:`agents.lib.registry`: the benchmark's tasks, conditions and controllers (the one place
  a controller name maps to its construction: :func:`agents.lib.registry.controller_for`);
  :mod:`agents.lib.report`: its statistics of a cell, tables, goals and figures.

Training:

- :mod:`agents.lib.training`: the runner of ``python -m agents.train`` (``agents.tune`` runs it
  per trial); :mod:`agents.lib.config`: typed RL Zoo style configs; :mod:`agents.lib.callbacks`:
  chaos metrics in TensorBoard; :mod:`agents.lib.features`: orbit-deviation observations;
  :mod:`agents.lib.normalizer`: ``VecNormalize`` statistics as data; :mod:`agents.lib.runlock`:
  one training per run folder; :mod:`agents.lib.starts`: start states of the reverse curriculum;
- :mod:`agents.lib.tasks`, :mod:`agents.lib.provenance`, :mod:`agents.lib.settings`: the task of
  an env id, the provenance of a run folder, settings dataclasses from a dict;
- :mod:`agents.lib.compat`: the old import paths (a ``DeprecationWarning`` for one release).
"""
