"""The paper's reproduction report (``lce-jump reproduce``, ``docs/reproduction.md``).

* :mod:`.paper` -- the paper's statements as data (examples, diagrams, claims) and the verdict
  rule on a diagram;
* :mod:`.reproduction` -- the stages of the reproduction, which compute the numbers;
* :mod:`.transients` -- the long-horizon stage (``--transients``) and its section;
* :mod:`.common` -- the JSON encoder and the load average.

It imports the simulator and the analysis layer; the command line (:mod:`lce_jump_env.cli`)
imports it, never the other way round.
"""
