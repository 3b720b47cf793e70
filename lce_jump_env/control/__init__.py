"""Run-time controllers of the balloon envs: the policy protocol, the loader of every saved
controller, and the controllers and planners themselves.

    import gymnasium as gym
    import lce_jump_env

    policy = lce_jump_env.load_policy("table_period1_apex")   # a shipped model, or a folder
    env = gym.make(policy.env_id, **policy.env_kwargs)
    obs, info = env.reset(seed=0)
    policy.reset(seed=0, env=env)       # checks that env is the one the policy was made for
    obs, r, term, trunc, info = env.step(policy.act(obs, info))

Modules:

- :mod:`.policies`: the :class:`~.policies.Policy` protocol (``reset``/``act``, ``batch(n)``),
  :func:`~.policies.load_policy` (data only: no pickle is opened unless trusted) and the
  policy classes of each kind of model folder (SB3, fitted Q, table, planner);
- :mod:`.controllers`: the classical controllers (constant, random, delayed feedback,
  return-map and section-map OGY) and ``rollout``;
- :mod:`.mpc`, :mod:`.tree`, :mod:`.lookahead`: the planners (model-predictive sampling, a
  search tree, fitted value iteration's one-step lookahead); they step copies of the plant;
- :mod:`.beattable`, :mod:`.qpolicy`, :mod:`.section`, :mod:`.lqr`, :mod:`.mlp`,
  :mod:`.features`, :mod:`.normalizer`, :mod:`.batch`, :mod:`.tasks`, :mod:`.folder`: what they
  are built of (the beat table, fitted-Q features, the section map and its LQR, the
  batch-invariant network evaluator, orbit features, observation statistics as data, the batch
  adapter, the task of an env id, reading a model folder).

Training, tuning and the benchmark are the repository's ``agents/`` scripts; they reach the
physics only through :class:`lce_jump_env.BalloonBatch`, as these controllers do.
"""

from __future__ import annotations

from .policies import Policy, load_policy, shipped_models

__all__ = ["Policy", "load_policy", "shipped_models"]
