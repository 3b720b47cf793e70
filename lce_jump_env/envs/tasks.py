"""The tasks of ``LCEBalloonJump``: what the reward asks of the jumping, one record per task.

A task is an immutable record of its weights and tolerances. Its reward is a sum of three named
terms, reported in ``info`` under stable keys:

``reward_<main>``
    a sum over the apexes (jump maxima) ``h_n`` reached during the step, one value per return;
``reward_ctrl``
    ``-w_ctrl * mean(a**2) * dt``: the effort of moving the control away from its nominal value
    (``a`` the clipped action in [-1, 1], ``dt`` the simulated duration of the step);
``reward_light``
    ``-w_light * I * tau_lit``: the light absorbed in the step (intensity ``I`` times the time
    ``tau_lit`` the coating was open, ``r > R_p``).

The per-return formulas are in each task's docstring. They are evaluated inside the numba step
kernel (:mod:`lce_jump_env.physics`); :func:`reference_return_reward` is the same formula in
plain Python, and the tests check the two agree.

Every per-return value of the control tasks lies in [0, 1], so ending an episode early (which
only a numerical failure can do) never pays.

The registered ids are built from axes in :mod:`.variants`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any, ClassVar, Mapping

import numpy as np

from ..params import check_number

__all__ = [
    "Task",
    "HeightTask",
    "PeriodicTask",
    "ChaoticTask",
    "TargetHeightTask",
    "TASKS",
    "make_task",
    "reference_return_reward",
    "ORBIT_2505",
    "DEFAULT_EPISODE_TIME",
]

# Layout of the float64 task vector the kernel reads (Task.as_array()).
(TASK_ID, T_LAG, T_SIGMA, T_TOL, T_W_MAIN, T_W_CTRL, T_W_LIGHT, T_TARGET, T_WINDOW, T_W_TARGET,
 T_SIGMA_TARGET) = range(11)
N_TASK = 11


def _finite(cls: str, name: str, v: Any, *, lo: float | None = None, lo_strict: bool = False,
            integer: bool = False) -> float:
    """``cls.name`` checked by :func:`lce_jump_env.params.check_number`; with ``integer`` a
    whole number (``2.0`` is one)."""
    x = check_number(f"{cls}.{name}", v, low=lo, strict=lo_strict)
    if integer and x != int(x):
        raise ValueError(f"{cls}.{name} must be a whole number, got {v!r}")
    return x


@dataclass(frozen=True)
class Task:
    """Base record: the weights every task shares. Use a subclass.

    Parameters
    ----------
    w_ctrl : float
        Weight of the control effort ``mean(a**2)`` per unit of simulated time.
    w_light : float
        Weight of the absorbed light ``I * tau_lit``.
    """

    name: ClassVar[str] = ""
    task_id: ClassVar[int] = -1
    main_term: ClassVar[str] = ""
    #: parameter overrides that put the balloon in the task's starting regime (chaotic jumping)
    default_params: ClassVar[dict[str, float]] = {"I": 0.51}
    #: warm-up (simulated time before the episode starts) the task's starting regime needs
    default_warmup: ClassVar[float] = 60.0
    #: whether ``info["is_success"]`` is defined
    has_success: ClassVar[bool] = True

    w_ctrl: float = 0.1
    w_light: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            integer = f.name in ("period", "window", "lags")
            lo = 1.0 if integer else (0.0 if f.name not in ("target", "offset") else None)
            strict = f.name in ("sigma", "tol", "sigma_target")
            object.__setattr__(self, f.name, (int if integer else float)(
                _finite(type(self).__name__, f.name, getattr(self, f.name), lo=lo,
                        lo_strict=strict, integer=integer)))

    @property
    def term_names(self) -> tuple[str, str, str]:
        """The ``info`` keys of the three reward terms."""
        return (self.main_term, "reward_ctrl", "reward_light")

    @property
    def lag(self) -> int:
        """How many past returns one return's reward looks back at."""
        return 0

    def as_array(self) -> np.ndarray:
        """The float64 vector the step kernel reads."""
        a = np.zeros(N_TASK)
        a[TASK_ID] = self.task_id
        a[T_LAG] = self.lag
        a[T_W_CTRL] = self.w_ctrl
        a[T_W_LIGHT] = self.w_light
        for name, idx in (("sigma", T_SIGMA), ("tol", T_TOL), ("w_main", T_W_MAIN),
                          ("target", T_TARGET), ("offset", T_TARGET), ("window", T_WINDOW), ("w_target", T_W_TARGET),
                          ("sigma_target", T_SIGMA_TARGET)):
            if hasattr(self, name):
                a[idx] = getattr(self, name)
        return a

    def to_dict(self) -> dict[str, Any]:
        """JSON-able ``task_kwargs`` that rebuild this task."""
        return asdict(self)


@dataclass(frozen=True)
class HeightTask(Task):
    """``height``: jump as high as possible, paying for the light used.

    Per step::

        reward_height = w_main * sum_n (h_n - offset)
        reward_light  = -w_light * I * tau_lit
        reward_ctrl   = -w_ctrl * mean(a**2) * dt

    with ``h_n`` the apex heights (centre height at the top of each jump, in units of the
    stress-free radius) reached in the step. A brighter light makes higher jumps but costs more;
    the light term makes the trade-off. No ``is_success``. With ``offset = 0`` (the default)
    the episode's reward counts the sum of the heights, which more frequent low jumps can buy
    as well as high ones; an ``offset`` near the typical height makes it a measure of the mean
    apex height instead (each jump pays what it exceeds the offset by).
    """

    name: ClassVar[str] = "height"
    task_id: ClassVar[int] = 0
    main_term: ClassVar[str] = "reward_height"
    has_success: ClassVar[bool] = False

    w_main: float = 1.0
    w_ctrl: float = 0.0
    w_light: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True)
class PeriodicTask(Task):
    """``periodic``: stabilise period-``k`` jumping, starting in the chaotic regime (OGY-style).

    Per return ``n`` (apex height ``h_n``)::

        e_n = |h_n - h_(n-k)|                     the Poincare-return error
        reward_periodic += w_main * exp(-e_n / sigma)
                         + w_target * exp(-|h_n - target| / sigma_target)

    and the control term ``-w_ctrl * mean(a**2) * dt``. ``is_success`` holds when each of the
    last ``window`` returns of the episode has ``e_n < tol``. The default regime (``I = 0.51``)
    is chaotic: apex heights wander over about 1-9 and ``e_n`` is of order 1.

    The target term (off by default, ``w_target = 0``) is training-time shaping toward a chosen
    orbit, e.g. ``target = 5.89``, the least unstable period-1 orbit of the default band
    (``agents/mpc.py``); it does not change ``is_success``.

    ``dense`` (off by default, 0; period 1 with ``decision="cycle"`` or ``"apex"`` only): a
    dense reward for holding the h = 2.505 orbit. The main term of a step is then
    ``w_main * exp(-q / dense)`` instead of the returns' terms, ``q`` the scaled cost-to-go of
    the section LQR of the state the step ends on (:mod:`lce_jump_env.envs.orbit`; ``q = 1``
    where the LQR's action reaches the band's edge). ``is_success`` is unchanged. At its default
    the field is not in :meth:`to_dict`.
    """

    name: ClassVar[str] = "periodic"
    task_id: ClassVar[int] = 1
    main_term: ClassVar[str] = "reward_periodic"

    period: int = 1
    sigma: float = 0.25
    tol: float = 0.05
    window: int = 10
    w_main: float = 1.0
    target: float = 0.0
    w_target: float = 0.0
    sigma_target: float = 0.5
    dense: float = 0.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.dense > 0 and self.period != 1:
            raise ValueError(f"PeriodicTask.dense rewards holding the period-1 orbit; it needs "
                             f"period = 1, got period = {self.period}")
        if self.dense > 0 and self.w_target > 0:
            raise ValueError("PeriodicTask.dense replaces the returns' terms, the target term "
                             "included: set w_target = 0 with dense")

    @property
    def lag(self) -> int:
        return self.period

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        if not d["dense"]:  # the records of the tasks without it stay as they were
            del d["dense"]
        return d


@dataclass(frozen=True)
class ChaoticTask(Task):
    """``chaotic``: sustain chaotic jumping, starting in a periodic regime ("restoring chaos").

    Per return ``n``::

        d_n = min_{j = 1..lags} |h_n - h_(n-j)|     distance to the recent returns
        reward_chaotic += w_main * min(1, d_n / sigma)

    so a return that repeats one of the last ``lags`` returns earns nothing, and any periodic
    jumping of period <= ``lags`` earns nothing once settled. ``is_success`` holds when each of the
    last ``window`` returns of the episode has ``d_n > tol``. The default regime (``I = 0.44``,
    after a 500-unit warm-up) is period-2 jumping for almost every start.
    """

    name: ClassVar[str] = "chaotic"
    task_id: ClassVar[int] = 2
    main_term: ClassVar[str] = "reward_chaotic"
    default_params: ClassVar[dict[str, float]] = {"I": 0.44}
    default_warmup: ClassVar[float] = 500.0

    lags: int = 8
    sigma: float = 0.25
    tol: float = 0.05
    window: int = 10
    w_main: float = 1.0

    @property
    def lag(self) -> int:
        return self.lags


@dataclass(frozen=True)
class TargetHeightTask(Task):
    """``target_height``: make every jump reach a given apex height.

    Per return ``n``::

        e_n = |h_n - target|
        reward_target += w_main * exp(-e_n / sigma)

    ``is_success`` holds when each of the last ``window`` returns of the episode has
    ``e_n < tol``.
    """

    name: ClassVar[str] = "target_height"
    task_id: ClassVar[int] = 3
    main_term: ClassVar[str] = "reward_target"

    target: float = 3.0
    sigma: float = 0.25
    tol: float = 0.1
    window: int = 10
    w_main: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.target <= 0:
            raise ValueError(f"TargetHeightTask.target must be > 0, got {self.target!r}")


TASKS: dict[str, type[Task]] = {
    cls.name: cls for cls in (HeightTask, PeriodicTask, ChaoticTask, TargetHeightTask)
}


def make_task(task: str | Task, task_kwargs: Mapping[str, Any] | None = None) -> Task:
    """Build a task from its name and kwargs (unknown names and fields are errors)."""
    if isinstance(task, Task):
        if task_kwargs:
            raise TypeError("task_kwargs cannot be combined with a Task instance")
        return task
    if not isinstance(task, str) or task not in TASKS:
        raise ValueError(f"unknown task {task!r}; expected one of {sorted(TASKS)}")
    cls = TASKS[task]
    kw = dict(task_kwargs or {})
    valid = [f.name for f in fields(cls)]
    unknown = sorted(set(kw) - set(valid))
    if unknown:
        raise TypeError(f"unknown task_kwargs {unknown} for task {task!r}; valid: {valid}")
    return cls(**kw)


def reference_return_reward(task: Task, history: np.ndarray) -> tuple[float, float, bool]:
    """The per-return reward of ``task`` for the newest return ``history[-1]``, in plain Python.

    ``history`` is the sequence of apex heights so far, oldest first. Returns
    ``(reward, error, ok)``: the term's contribution, the return error (NaN where the task has
    none or the history is too short) and whether the return counts towards ``is_success``.
    This is the specification the kernel is tested against.
    """
    h = np.asarray(history, dtype=float)
    hn = float(h[-1])
    n = h.size
    if isinstance(task, HeightTask):
        return task.w_main * (hn - task.offset), math.nan, False
    if isinstance(task, PeriodicTask):
        k = task.period
        shaping = task.w_target * math.exp(-abs(hn - task.target) / task.sigma_target)
        if n <= k:
            return shaping, math.nan, False
        e = abs(hn - float(h[-1 - k]))
        return task.w_main * math.exp(-e / task.sigma) + shaping, e, e < task.tol
    if isinstance(task, ChaoticTask):
        if n < 2:
            return 0.0, math.nan, False
        d = min(abs(hn - float(h[-1 - j])) for j in range(1, min(task.lags, n - 1) + 1))
        return task.w_main * min(1.0, d / task.sigma), d, d > task.tol
    if isinstance(task, TargetHeightTask):
        e = abs(hn - task.target)
        return task.w_main * math.exp(-e / task.sigma), e, e < task.tol
    raise TypeError(f"not a task: {task!r}")


# ----------------------------------------------------------------------------------------------
# What the registered variants (:mod:`.variants`) share
# ----------------------------------------------------------------------------------------------
#: Default episode length in simulated time (about 118 beating cycles and 108 jumps).
DEFAULT_EPISODE_TIME = 400.0

#: The period-1 jumping orbit of one jump per beat at I = 0.51 (apex h = 2.505, Floquet
#: multiplier -2.34): its state ``(y, ydot, r, rdot, phi)`` at a maximum of ``r``, the fixed
#: point of the cycle variant's section map at a = 0 (``lce_jump_env.control.section.section_model``:
#: Newton on exact copies of the env's core, residual 4e-14).
ORBIT_2505 = (1.4134855461311024, 1.3583321852160082, 1.405539986274484, 0.0, 0.2304215431741128)
