"""Train SB3 PPO or SAC on the batched balloon env.


    python -m agents.train --algo ppo --env LCEBalloonJump-v0 [--task periodic|chaotic|height|target_height]
        [--config configs/ppo.yaml] [--total-timesteps N] [--seed S] [--n-envs N] [--run-dir DIR]
    python -m agents.train --resume DIR [--total-timesteps N] [--trust-pickle]

The env is the numba-batched SB3 adapter (:func:`lce_jump_env.envs.vector.make_sb3_vec_env`), wrapped
in ``VecMonitor`` and, where the config says so, ``VecNormalize``. Evaluation every
``--eval-freq`` steps on fixed seeds (``EVAL_SEED``, apart from the training seeds) through
``EvalCallback`` plus the chaos metrics of :mod:`agents.lib.callbacks`; TensorBoard logs, checkpoints
and a progress bar. Ctrl-C saves the model and the normaliser; ``--resume`` continues a run from
its folder, keeping the step count and appending to its ``monitor.csv``, from ``model.zip`` or
from the newest complete checkpoint when that is newer (a run killed before its first save). While
a training runs, its folder holds ``train.lock`` (pid, process start time, host:
:mod:`agents.lib.runlock`): a second training into the same folder is refused, and so is a new run
into a folder that holds another run. Every file is written whole (a temporary file renamed:
:func:`agents.lib.provenance.atomic_write`), so a run killed while saving keeps its previous files.

A run folder holds ``config.yaml`` (the resolved RL Zoo block), ``command.txt``, ``meta.json``
(package version, git commit, library versions, wall time, status; strict JSON, ``null`` for a
missing value), ``model.zip``, ``vecnormalize.npz`` (the normaliser's statistics, data only: see
:mod:`lce_jump_env.control.normalizer`), ``monitor.csv``, ``eval/`` (``evaluations.npz``,
``chaos_metrics.jsonl``), ``best/``, ``checkpoints/`` (each model with its normaliser as
``.npz``) and ``tb/``. ``--resume`` reads the normaliser from ``vecnormalize.npz``; a run that has
only SB3's ``vecnormalize.pkl`` (a pickle, which runs code when loaded) resumes only with
``--trust-pickle``. Model files are loaded without unpickling: the fields SB3 pickles are rebuilt
from the run's config (:func:`agents.lib.training.load_model`); a file with other pickled fields
is refused unless ``--trust-pickle``. ``--export DIR`` copies the best model (or the final one),
its normaliser and the run's records (as strict JSON) to ``DIR`` (how ``lce_jump_env/models/`` is made).

The runner is :func:`agents.lib.training.run_training`.
"""

from __future__ import annotations

import sys

from .lib.training import run_training


def main(argv: list[str] | None = None) -> int:
    return run_training(argv)


if __name__ == "__main__":
    sys.exit(main())
