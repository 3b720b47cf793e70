"""Episodes of a policy on fixed seeds: batched on the vector env, or one env per seed.

:func:`run_episodes` runs one episode per seed on the numba vector env (all seeds at once, in
chunks of ``chunk`` envs) and returns an :class:`Outcome` per seed; :func:`run_single` runs the
same episodes one ``gymnasium.make`` env at a time through the single-env protocol
(``policy.reset``, ``policy.act``). The two agree seed by seed, bit for bit, for every policy of
:mod:`lce_jump_env.control.policies` (tested): an outcome never depends on how many episodes run together.

Past the episode's time limit the episode goes on for ``hold_steps`` more decisions under the
same policy, which asks whether the orbit reached still holds after the limit (the return and
the other metrics are of the episode proper).

A policy (``needs_simulator = False``) is handed only what its sensors tell it of the step's
``info`` (:func:`lce_jump_env.control.controllers.policy_info`: the time, the apexes of the
step, the coating flag and the apex height as sensed); a planner keeps the env's full
``info``. The outcomes are computed from the truth.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Sequence

import numpy as np

__all__ = ["Outcome", "run_episodes", "run_single", "hold_steps_for", "BEATS_AFTER", "BEAT_TIME"]

#: beats of the balloon after the time limit over which an orbit must hold
BEATS_AFTER = 240
#: the duration of one beat (one cycle of r) at the benchmark's intensities
BEAT_TIME = 3.4


def hold_steps_for(env_id: str, env_kwargs: dict[str, Any] | None = None,
                   beats: int = BEATS_AFTER) -> int:
    """Decisions that span ``beats`` beats: one per beat with ``decision='cycle'`` (and per
    jump with ``decision='apex'``, about one per beat), else ``beats * BEAT_TIME / control_dt``."""
    import gymnasium as gym

    kw = {**(gym.spec(env_id).kwargs or {}), **(env_kwargs or {})}
    if kw.get("decision", "fixed") in ("cycle", "apex"):
        return int(beats)
    return int(math.ceil(beats * BEAT_TIME / float(kw.get("control_dt", 0.5))))


@dataclass
class Outcome:
    """What one episode gave. ``success``: the task's ``is_success`` at the last step of the
    episode (None for tasks without one; the env counts no return of a balloon whose beating
    died); ``on_target``: the fraction of the second half's
    steps with ``is_success``; ``holds``: ``success`` and ``is_success`` at every step of the
    ``hold_steps`` after the limit (None when not run); ``stabilised_at``: the returns before
    ``is_success`` last turned true (NaN without success)."""

    seed: int
    episode_return: float
    success: bool | None
    on_target: float
    holds: bool | None
    apex_mean: float
    n_apexes: int
    control_effort: float
    stabilised_at: float
    sim_failed: bool
    actions_hash: int

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


class _Recorder:
    def __init__(self, n: int, steps: int, hold: int):
        self.n, self.steps, self.hold = n, steps, hold
        self.ret = np.zeros(n)
        self.succ_steps = np.zeros(n)
        self.success = np.zeros(n, bool)
        self.has_success = False
        self.hold_ok = np.ones(n, bool)
        self.alive = np.ones(n, bool)
        self.failed = np.zeros(n, bool)
        self.a2 = np.zeros(n)
        self.apex_sum = np.zeros(n)
        self.apex_n = np.zeros(n, np.int64)
        self.stab = np.full(n, math.nan)
        self.was = np.zeros(n, bool)
        self.hash = np.zeros(n, np.uint64)

    def record(self, k: int, a: np.ndarray, r: np.ndarray, term: np.ndarray,
               succ: np.ndarray | None, apex: np.ndarray | None, nap: np.ndarray) -> None:
        """Step ``k`` (0-based) of rows: reward ``r``, success flags, apexes (NaN: none)."""
        live = self.alive.copy()
        in_ep = k < self.steps
        aa = np.asarray(a, np.float64).reshape(self.n, -1)
        if in_ep:
            self.ret += np.where(live, r, 0.0)
            self.a2 += np.where(live, np.mean(aa ** 2, axis=1), 0.0)
            if apex is not None:
                got = live & np.isfinite(apex)
                self.apex_sum += np.where(got, apex, 0.0)
                self.apex_n += got
            # a 64-bit fingerprint of the action sequence (equal runs have equal hashes)
            bits = np.ascontiguousarray(aa.astype(np.float64)).view(np.uint64).reshape(self.n, -1)
            h = self.hash
            for c in range(bits.shape[1]):
                h = (h * np.uint64(1099511628211)) ^ np.where(live, bits[:, c], np.uint64(0))
            self.hash = h
        if succ is not None:
            self.has_success = True
            s = succ & live & ~term
            if in_ep:
                if k >= self.steps // 2:
                    self.succ_steps += s
                turned = s & ~self.was
                self.stab = np.where(turned, nap, self.stab)
                self.was = s
                if k == self.steps - 1:
                    self.success = s.copy()
            else:
                self.hold_ok &= s | ~self.success
        fail = term & live
        self.failed |= fail
        if in_ep:
            self.success &= ~fail
        else:
            self.hold_ok &= ~fail
        self.alive &= ~term

    def outcomes(self, seeds: Sequence[int]) -> list[Outcome]:
        half = self.steps - self.steps // 2
        out = []
        for i, s in enumerate(seeds):
            has = self.has_success
            succ = bool(self.success[i]) if has else None
            out.append(Outcome(
                seed=int(s), episode_return=float(self.ret[i]), success=succ,
                on_target=float(self.succ_steps[i] / half) if has else math.nan,
                holds=(bool(self.success[i] and self.hold_ok[i]) if has and self.hold else None),
                apex_mean=float(self.apex_sum[i] / self.apex_n[i]) if self.apex_n[i] else math.nan,
                n_apexes=int(self.apex_n[i]), control_effort=float(self.a2[i] / self.steps),
                stabilised_at=float(self.stab[i]) if succ else math.nan,
                sim_failed=bool(self.failed[i]), actions_hash=int(self.hash[i])))
        return out


def _masked(info: dict[str, Any], key: str, n: int) -> np.ndarray | None:
    if key not in info:
        return None
    v = np.asarray(info[key], dtype=float)
    m = info.get("_" + key)
    if m is not None:
        v = np.where(m, v, np.nan)
    return v


def _given_batch(info: dict[str, Any], policy: Any, plant: Any) -> list[dict[str, Any]]:
    """The per-env infos a batch controller is handed: what its sensors tell a policy
    (:func:`lce_jump_env.control.controllers.policy_infos`), the env's full info to a planner."""
    from lce_jump_env.control.controllers import policy_infos, row_info

    if policy.needs_simulator:
        return [row_info(info, i) for i in range(plant.n)]
    return policy_infos(info, plant)


def _env_kwargs(policy: Any, env_kwargs: dict[str, Any] | None,
                base_kwargs: dict[str, Any] | None) -> dict[str, Any]:
    base = policy.env_kwargs if base_kwargs is None else base_kwargs
    return {**base, **(env_kwargs or {})}


def run_episodes(policy: Any, seeds: Sequence[int], *, env_kwargs: dict[str, Any] | None = None,
                 base_kwargs: dict[str, Any] | None = None, env_id: str | None = None,
                 steps: int | None = None, hold_steps: int = 0, chunk: int = 256,
                 progress: Any = None) -> list[Outcome]:
    """One episode of ``policy`` per seed on the vector env of ``env_id`` (default
    ``policy.env_id``), built with ``env_kwargs`` over ``base_kwargs`` (default: the policy's
    own), e.g. the robustness options ``obs_noise``, ``observe_phi``, ``param_jitter``."""
    import gymnasium as gym

    from lce_jump_env.plant import plant_of

    seeds = [int(s) for s in seeds]
    kw = _env_kwargs(policy, env_kwargs, base_kwargs)
    env_id = env_id or policy.env_id
    steps = int(steps or gym.spec(env_id).max_episode_steps)
    total = steps + int(hold_steps)
    out: list[Outcome] = []
    for c0 in range(0, len(seeds), chunk):
        sd = seeds[c0:c0 + chunk]
        n = len(sd)
        venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point",
                            max_episode_steps=total, **kw)
        obs, info = venv.reset(seed=sd)
        ctrl = policy.batch(n)
        if hasattr(ctrl, "attach"):
            ctrl.attach(venv)
        ctrl.reset(sd)
        needs_info = getattr(ctrl, "needs_info", True)
        plant = plant_of(venv)
        infos = _given_batch(info, policy, plant) if needs_info else None
        rec = _Recorder(n, steps, int(hold_steps))
        for k in range(total):
            a = np.clip(np.asarray(ctrl.act_batch(obs, infos), np.float64).reshape(n, -1), -1, 1)
            obs, r, term, trunc, info = venv.step(a.astype(np.float32))
            succ = info.get("is_success")
            succ = None if succ is None else np.asarray(succ, bool) & info.get("_is_success", True)
            rec.record(k, a.astype(np.float32), r, np.asarray(term, bool), succ,
                       _masked(info, "apex_height", n),
                       np.asarray(info.get("episode_n_apexes", np.zeros(n)), float))
            if needs_info:
                infos = _given_batch(info, policy, plant)
            if progress is not None:
                progress.update(n)
            if not rec.alive.any():
                break
        venv.close()
        out.extend(rec.outcomes(sd))
    return out


def run_single(policy: Any, seeds: Sequence[int], *, env_kwargs: dict[str, Any] | None = None,
               base_kwargs: dict[str, Any] | None = None, env_id: str | None = None,
               steps: int | None = None, hold_steps: int = 0) -> list[Outcome]:
    """The episodes of :func:`run_episodes`, one ``gymnasium.make`` env per seed, through
    ``policy.reset(seed, env)`` and ``policy.act(obs, info)``."""
    import gymnasium as gym

    from lce_jump_env.control.controllers import policy_info

    kw = _env_kwargs(policy, env_kwargs, base_kwargs)
    env_id = env_id or policy.env_id
    steps = int(steps or gym.spec(env_id).max_episode_steps)
    total = steps + int(hold_steps)
    out = []
    for s in seeds:
        env = gym.make(env_id, max_episode_steps=total, **kw)
        obs, info = env.reset(seed=int(s))
        policy.reset(seed=int(s), env=env.unwrapped)
        core = env.unwrapped.core
        rec = _Recorder(1, steps, int(hold_steps))
        for k in range(total):
            seen = info if policy.needs_simulator else policy_info(info, core.sensed_apexes([0])[0])
            a = np.clip(np.asarray(policy.act(obs, seen), np.float64).reshape(1, -1), -1, 1)
            obs, r, term, trunc, info = env.step(a[0].astype(np.float32))
            succ = np.array([bool(info["is_success"])]) if "is_success" in info else None
            apex = np.array([info.get("apex_height", math.nan)], float)
            rec.record(k, a.astype(np.float32), np.array([r]), np.array([term]), succ, apex,
                       np.array([float(info.get("episode_n_apexes", 0))]))
            if term:
                break
        env.close()
        out.extend(rec.outcomes([s]))
    return out
