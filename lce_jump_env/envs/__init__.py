"""The Gymnasium layer: the envs over the plant model :class:`~lce_jump_env.plant.BalloonBatch`.

* :mod:`.tasks` -- the reward tasks;
* :mod:`.variants` -- the registered ids, built from axes (``VARIANTS``);
* :mod:`.core` -- :class:`~.core.EnvSettings` (the validated kwargs) and the env's constants;
* :mod:`.env` -- :class:`~.env.LCEBalloonJumpEnv`, the single env (a batch of one);
* :mod:`.batch` -- :class:`~.batch.VecBatch`, what the vector front ends share;
* :mod:`.vector` -- :class:`~.vector.LCEBalloonJumpVectorEnv` and :func:`~.vector.make_sb3_vec_env`;
* :mod:`.sb3` -- the Stable-Baselines3 ``VecEnv`` adapter (imported on first use);
* :mod:`.render` -- the frames of ``render_mode="rgb_array"``.

It imports the simulator and the analysis layer, never the command line or the report. The env
ids are registered by ``import lce_jump_env``; nothing here is imported until an env is made.
"""
