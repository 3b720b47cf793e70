"""The library of ``agents/``: what its scripts share (scripts import it and never each other).

- :mod:`agents.lib.tasks`: the task an env id builds and the targets of its chaos metrics;
- :mod:`agents.lib.provenance`: the git commit and the provenance every run folder records;
- :mod:`agents.lib.lqr`: the discrete LQR (one Riccati recursion for every controller);
- :mod:`agents.lib.lookahead`: the one-beat model and the one-step lookahead controller of a
  fitted value (:mod:`agents.fvi` trains it);
- :mod:`agents.lib.starts`: start-state sampling of the reverse curriculum
  (:mod:`agents.curriculum` collects the pool).

The other library modules of ``agents/`` (``config``, ``controllers``, ``mpc``, ``features``,
``metrics``, ``callbacks``, ``normalizer``, ``policies``, ...) still sit beside the scripts.
"""
