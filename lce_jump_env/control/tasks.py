"""The task an env id builds, and the targets of the chaos metrics of a task."""

from __future__ import annotations

from typing import Any

from lce_jump_env.envs.tasks import Task, make_task

from .folder import ConfigError

__all__ = ["task_of", "task_targets"]


def task_of(env_id: str, env_kwargs: dict[str, Any]) -> Task:
    """The :class:`~lce_jump_env.envs.tasks.Task` an env id with ``env_kwargs`` builds."""
    import gymnasium as gym

    try:
        spec = gym.spec(env_id)
    except gym.error.Error as e:
        raise ConfigError(f"unknown env id {env_id!r}: {e}") from None
    kw = {**(spec.kwargs or {}), **env_kwargs}
    return make_task(kw.get("task", "periodic"), kw.get("task_kwargs"))


def task_targets(task: Any) -> tuple[int, float, int]:
    """``(period, tol, window)`` the chaos metrics of ``task`` use."""
    return int(getattr(task, "period", 1)), float(getattr(task, "tol", 0.05)), \
        int(getattr(task, "window", 10))
