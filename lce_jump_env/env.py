"""``LCEBalloonJumpEnv``: the Gymnasium environment of the self-jumping LCE balloon.

The env is thin: :class:`EnvSettings` validates the constructor kwargs once and turns them into
the arrays the step kernel reads, and :class:`~lce_jump_env.plant.BalloonBatch` (the public
plant model, :mod:`lce_jump_env.plant`) holds the state of a batch of envs and runs the kernel
(:mod:`lce_jump_env.physics`). The single env is a batch of one; the vector envs of
:mod:`lce_jump_env.vector` are the same batch with more rows, so one env gives identical results
alone or in a batch. ``BatchCore`` is the batch's former name (an alias).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import physics as K
from .params import (DEFAULT_STATE0, PARAM_NAMES, BalloonParams, as_options, as_real_array, as_state,
                     check_number)
from .plant import (EV_ROWS, HIST_LEN, OBS_CENTER, OBS_CLIP, OBS_NAMES, OBS_SCALE, PERIOD_MAX,
                    STATE_ARRAYS, BalloonBatch)
from .simulate import SimulationError  # noqa: F401 - re-exported (was defined for this module)
from .tasks import Task, make_task

__all__ = ["LCEBalloonJumpEnv", "EnvSettings", "BalloonBatch", "BatchCore", "CONTROLS", "DECISIONS",
           "STATE_ARRAYS", "OBS_CENTER", "OBS_SCALE", "OBS_CLIP", "OBS_NAMES"]

CONTROLS = {"intensity": K.CTRL_INTENSITY, "painting_radius": K.CTRL_RADIUS, "both": K.CTRL_BOTH}
DECISIONS = {"fixed": K.DEC_FIXED, "cycle": K.DEC_CYCLE}

#: Event-integrator tolerance of the env. Looser than simulate()'s 1e-10 (twice as fast);
#: trajectories are deterministic at any tolerance, and the attractor statistics do not change.
ENV_RTOL = 1e-8
ENV_ATOL = 1e-8
_H_MAX = 0.5
# the former private names of the constants now public in lce_jump_env.plant
_HIST = HIST_LEN
_EV_ROWS = EV_ROWS
_PERIOD_MAX = PERIOD_MAX

STEP = K.STEP

#: the batch of envs under its former name
BatchCore = BalloonBatch
#: relative sizes of ``start_noise`` on ``(y, ydot, r, rdot, phi)`` (``rdot`` stays on the section)
START_NOISE_SCALE = np.array([1.0, 1.0, 0.3, 0.0, 0.15])


def _pos(name: str, v: Any, *, strict: bool = True, allow_none: bool = False) -> float | None:
    if v is None and allow_none:
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name} must be a number, got {v!r}")
    x = float(v)
    if not math.isfinite(x) or (x <= 0 if strict else x < 0):
        raise ValueError(f"{name} must be a finite number {'>' if strict else '>='} 0, got {v!r}")
    return x


def _param_ranges(ranges: Mapping[str, Sequence[float]] | None) -> dict[str, tuple[float, float]]:
    out: dict[str, tuple[float, float]] = {}
    if ranges is None:
        return out
    if not isinstance(ranges, Mapping):
        raise TypeError(f"param_ranges must be a mapping name -> (low, high), got {ranges!r}")
    for name in sorted(ranges):
        if name not in PARAM_NAMES:
            raise ValueError(f"param_ranges: unknown parameter {name!r}; valid: {list(PARAM_NAMES)}")
        try:
            lo, hi = (float(x) for x in ranges[name])
        except (TypeError, ValueError):
            raise ValueError(f"param_ranges[{name!r}] must be (low, high), got {ranges[name]!r}") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
            raise ValueError(f"param_ranges[{name!r}] needs finite low <= high, got {(lo, hi)}")
        BalloonParams(**{name: lo})  # both ends must be physical
        BalloonParams(**{name: hi})
        out[name] = (lo, hi)
    return out


@dataclass
class EnvSettings:
    """The validated configuration of an env (shared by every env of a batch).

    Built by :meth:`from_kwargs` from the constructor kwargs of :class:`LCEBalloonJumpEnv`;
    see there for their meaning.
    """

    task: Task
    control: str
    decision: str
    control_dt: float
    params: BalloonParams
    param_ranges: dict[str, tuple[float, float]]
    intensity_band: float
    radius_band: float
    init_noise: float
    warmup: float
    n_obs_apexes: int
    max_cycle_time: float
    rtol: float
    atol: float
    obs_noise: float = 0.0
    observe_phi: bool = True
    param_jitter: float = 0.0
    start_state: np.ndarray | None = None
    start_noise: float = 0.0
    action_levels: int = 0
    cfg: np.ndarray = field(repr=False, default=None)
    icfg: np.ndarray = field(repr=False, default=None)
    task_array: np.ndarray = field(repr=False, default=None)

    @classmethod
    def check_names(cls, kwargs: Mapping[str, Any], owner: str) -> None:
        """Raise a ``TypeError`` naming any keyword that is not a setting."""
        import inspect

        valid = [n for n in inspect.signature(cls.from_kwargs).parameters]
        bad = sorted(set(kwargs) - set(valid))
        if bad:
            raise TypeError(f"{owner} got unknown argument(s) {bad}; valid settings: {valid}")

    @classmethod
    def from_kwargs(
        cls,
        task: str | Task = "periodic",
        task_kwargs: Mapping[str, Any] | None = None,
        control: str = "intensity",
        decision: str = "fixed",
        control_dt: float = 0.5,
        params: BalloonParams | Mapping[str, float] | None = None,
        param_ranges: Mapping[str, Sequence[float]] | None = None,
        intensity_band: float = 0.05,
        radius_band: float = 0.05,
        init_noise: float = 0.01,
        warmup: float | None = None,
        n_obs_apexes: int | None = None,
        max_cycle_time: float = 20.0,
        rtol: float = ENV_RTOL,
        atol: float = ENV_ATOL,
        obs_noise: float = 0.0,
        observe_phi: bool = True,
        param_jitter: float = 0.0,
        start_state: Sequence[float] | None = None,
        start_noise: float = 0.0,
        action_levels: int = 0,
    ) -> "EnvSettings":
        t = make_task(task, task_kwargs)
        if control not in CONTROLS:
            raise ValueError(f"unknown control {control!r}; expected one of {list(CONTROLS)}")
        if decision not in DECISIONS:
            raise ValueError(f"unknown decision {decision!r}; expected one of {list(DECISIONS)}")
        base = BalloonParams(**t.default_params)
        if params is not None:
            if isinstance(params, BalloonParams):
                p = params
            elif isinstance(params, Mapping):
                p = base.replace(**dict(params))
            else:
                raise TypeError(f"params must be a BalloonParams or a mapping, got {params!r}")
        else:
            p = base
        ranges = _param_ranges(param_ranges)
        ib = _pos("intensity_band", intensity_band, strict=False)
        rb = _pos("radius_band", radius_band, strict=False)
        lo_I = min([p.I] + [r[0] for n, r in ranges.items() if n == "I"])
        lo_R = min([p.R_p] + [r[0] for n, r in ranges.items() if n == "R_p"])
        if control in ("intensity", "both") and lo_I - ib < 0:
            raise ValueError(f"intensity_band = {ib:g} would make the intensity negative "
                             f"(nominal I = {lo_I:g})")
        if control in ("painting_radius", "both") and lo_R - rb <= 0:
            raise ValueError(f"radius_band = {rb:g} would make the painting radius <= 0 "
                             f"(nominal R_p = {lo_R:g})")
        if n_obs_apexes is None:
            n_obs_apexes = max(4, 2 * t.lag) if t.lag <= 8 else 16
        if isinstance(n_obs_apexes, bool) or not isinstance(n_obs_apexes, (int, np.integer)) \
                or not 1 <= n_obs_apexes <= HIST_LEN:
            raise ValueError(f"n_obs_apexes must be an integer in [1, {HIST_LEN}], got {n_obs_apexes!r}")
        if not isinstance(observe_phi, (bool, np.bool_)):
            raise TypeError(f"observe_phi must be True or False, got {observe_phi!r}")
        jit = _pos("param_jitter", param_jitter, strict=False)
        if jit >= 0.5:
            raise ValueError(f"param_jitter is a relative half-width (0.02 = +-2 % of every "
                             f"parameter); it must be < 0.5, got {param_jitter!r}")
        if jit > 0:  # both ends of the jitter must be physical for every parameter
            BalloonParams(*(p.as_array() * (1 - jit)).tolist())
            BalloonParams(*(p.as_array() * (1 + jit)).tolist())
        s0 = None if start_state is None else as_state(start_state)
        s_noise = _pos("start_noise", start_noise, strict=False)
        if s_noise > 0 and s0 is None:
            raise ValueError("start_noise perturbs start_state: pass start_state too")
        levels = check_number("action_levels", action_levels, integer=True, low=0)
        if levels == 1:
            raise ValueError("action_levels must be 0 (a continuous Box action) or >= 2 (a "
                             "Discrete action over that many evenly spaced levels of the band)")
        if t.lag >= HIST_LEN:
            raise ValueError(f"the task looks back {t.lag} returns; at most {HIST_LEN - 1} are kept")
        s = cls(
            task=t, control=control, decision=decision,
            control_dt=_pos("control_dt", control_dt), params=p, param_ranges=ranges,
            intensity_band=ib, radius_band=rb, init_noise=_pos("init_noise", init_noise, strict=False),
            warmup=_pos("warmup", t.default_warmup if warmup is None else warmup, strict=False),
            n_obs_apexes=int(n_obs_apexes), max_cycle_time=_pos("max_cycle_time", max_cycle_time),
            rtol=_pos("rtol", rtol), atol=_pos("atol", atol),
            obs_noise=_pos("obs_noise", obs_noise, strict=False), observe_phi=bool(observe_phi),
            param_jitter=jit, start_state=s0, start_noise=s_noise, action_levels=levels)
        s.cfg = np.zeros(K.N_CFG)
        s.cfg[K.C_DT] = s.control_dt
        s.cfg[K.C_MAX_CYCLE] = s.max_cycle_time
        s.cfg[K.C_MIN_CYCLE] = 0.5  # a beating cycle lasts ~3.4: a later maximum of r is the next one
        s.cfg[K.C_RTOL] = s.rtol
        s.cfg[K.C_ATOL] = s.atol
        s.cfg[K.C_HMAX] = _H_MAX
        s.cfg[K.C_I_BAND] = s.intensity_band
        s.cfg[K.C_RP_BAND] = s.radius_band
        s.cfg[K.C_OBS_CLIP] = OBS_CLIP
        s.cfg[K.C_PERIOD_ATOL] = getattr(t, "tol", 0.02)
        s.icfg = np.zeros(K.N_ICFG, dtype=np.int64)
        s.icfg[K.I_CONTROL] = CONTROLS[control]
        s.icfg[K.I_DECISION] = DECISIONS[decision]
        s.icfg[K.I_MAX_STEPS] = 1_000_000
        s.icfg[K.I_N_OBS_APEX] = s.n_obs_apexes
        s.icfg[K.I_PERIOD_MAX] = PERIOD_MAX
        s.task_array = t.as_array()
        return s

    def check_nominal(self, p: BalloonParams) -> BalloonParams:
        """``p`` if the action band keeps the controls physical around it as nominal set (``I``
        stays >= 0, ``R_p`` > 0), else a ``ValueError``: the check of every nominal set that
        an env takes after its construction (``set_params``, per-env ``params``)."""
        if self.control != "painting_radius" and p.I - self.intensity_band < 0:
            raise ValueError(f"intensity_band = {self.intensity_band:g} would make I negative "
                             f"(I = {p.I:g})")
        if self.control != "intensity" and p.R_p - self.radius_band <= 0:
            raise ValueError(f"radius_band = {self.radius_band:g} would make R_p <= 0 "
                             f"(R_p = {p.R_p:g})")
        return p

    @property
    def act_dim(self) -> int:
        return 2 if self.control == "both" else 1

    @property
    def obs_dim(self) -> int:
        return K.N_OBS_STATE + self.n_obs_apexes

    @property
    def period_tol(self) -> float:
        return float(self.cfg[K.C_PERIOD_ATOL])

    def single_spaces(self) -> tuple[spaces.Box, spaces.Space]:
        """``(observation_space, action_space)`` of one env: a ``Box(-1, 1)`` action, or with
        ``action_levels = n`` a ``Discrete(n)`` (``MultiDiscrete([n, n])`` for ``control =
        'both'``)."""
        obs = spaces.Box(-OBS_CLIP, OBS_CLIP, (self.obs_dim,), np.float32)
        n = self.action_levels
        if not n:
            return obs, spaces.Box(-1.0, 1.0, (self.act_dim,), np.float32)
        if self.act_dim == 1:
            return obs, spaces.Discrete(n)
        return obs, spaces.MultiDiscrete([n] * self.act_dim)

    @property
    def levels(self) -> np.ndarray:
        """The band's levels of a discrete action, ``-1 + 2 k / (n - 1)``: the float32 values
        ``np.linspace(-1, 1, n)`` as a continuous-action env receives them, so level ``k`` and
        the action ``levels[k]`` step the plant alike, bit for bit."""
        return np.linspace(-1.0, 1.0, self.action_levels).astype(np.float32).astype(np.float64)

    def action_values(self, a: np.ndarray, name: str = "action") -> np.ndarray:
        """The normalised actions (in [-1, 1]) of checked finite actions ``a``: ``a`` itself,
        or with ``action_levels`` the levels of integer indices (an error names a bad one)."""
        n = self.action_levels
        if not n:
            return a
        k = np.rint(a)
        if np.any(k != a) or np.any(k < 0) or np.any(k >= n):
            bad = a[(k != a) | (k < 0) | (k >= n)]
            raise ValueError(f"{name} must be integer levels in [0, {n - 1}] (action_levels = "
                             f"{n}), got {bad.tolist()}")
        return self.levels[k.astype(np.int64)]

    def draw_start(self, rng: np.random.Generator, options: Mapping[str, Any] | None,
                   params: BalloonParams | None = None
                   ) -> tuple[np.ndarray, np.ndarray, float]:
        """Draw the start of an episode: ``(state, parameter array, warm-up)``.

        ``params`` (default the settings' nominal set) is randomised over ``param_ranges``
        (names in sorted order, one uniform draw each), then ``options["params"]`` set fields
        exactly. The state is :data:`DEFAULT_STATE0` with ``(y, ydot, r, rdot)`` perturbed by
        ``init_noise * U(-1, 1)``, or exactly ``options["state"]``. With ``param_jitter``, every
        parameter is then multiplied by ``1 + param_jitter * U(-1, 1)`` (the plant differs from
        the nominal model that controllers know).
        """
        opts = as_options(options)
        unknown = sorted(set(opts) - {"state", "params", "warmup"})
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; expected 'state', 'params', 'warmup'")
        p = params if params is not None else self.params
        if self.param_ranges:
            draws = {n: float(rng.uniform(lo, hi)) for n, (lo, hi) in self.param_ranges.items()}
            p = p.replace(**draws)
        if opts.get("params") is not None:
            over = opts["params"]
            if isinstance(over, BalloonParams):
                p = over
            elif isinstance(over, Mapping):
                p = p.replace(**dict(over))
            else:
                raise TypeError(f"options['params'] must be a mapping or BalloonParams, got {over!r}")
        noise = rng.uniform(-1.0, 1.0, 4)
        if self.param_jitter > 0:  # the plant differs from the nominal model (mismatch)
            pa = p.as_array() * (1.0 + self.param_jitter * rng.uniform(-1.0, 1.0, len(PARAM_NAMES)))
            p = BalloonParams(*pa.tolist())
        if opts.get("state") is not None:
            s = as_state(opts["state"])
        elif self.start_state is not None:  # a given start, perturbed by start_noise
            s = self.start_state.copy()
            if self.start_noise > 0:
                s += self.start_noise * START_NOISE_SCALE * rng.standard_normal(5)
                s[0] = max(s[0], 0.0)
        else:
            s = np.array(DEFAULT_STATE0, dtype=np.float64)
            s[:4] += self.init_noise * noise
        w = self.warmup if opts.get("warmup") is None else _pos("options['warmup']", opts["warmup"],
                                                                 strict=False)
        return s, p.as_array(), w

    @property
    def disturbed(self) -> bool:
        """Whether the observation is disturbed (sensor noise or an unobserved ``phi``)."""
        return self.obs_noise > 0 or not self.observe_phi

    def sensor_rng(self, rng: np.random.Generator) -> np.random.Generator | None:
        """The generator of an episode's sensor noise, drawn from the env's ``rng`` after
        :meth:`draw_start` (``None`` without noise, so noise-free episodes draw nothing)."""
        if self.obs_noise <= 0:
            return None
        return np.random.default_rng(int(rng.integers(2**63)))


class LCEBalloonJumpEnv(gym.Env):
    """## Description

    A liquid crystal elastomer (LCE) balloon under steady light beats by itself: while its radius
    ``r`` exceeds the painting radius ``R_p`` the opaque coating cracks open, light converts
    trans isomers to cis (fraction ``phi``), the membrane contracts, the balloon shrinks, the
    coating closes, the cis isomers relax and it swells again. Resting on an elastic substrate
    (Hertz contact) the beating throws the balloon into the air. Depending on the light the
    jumping is periodic or chaotic (Sun, Dai, Li & Xu, Polymers 15, 4651, 2023). The agent
    modulates the light intensity ``I`` and/or the painting radius ``R_p`` (an actuated coating)
    within a band around their nominal values to shape the sequence of jump heights: stabilise a
    periodic orbit out of chaos (OGY-style), restore chaos, jump high, or hit a target height.

    Time is dimensionless (unit: the cis-to-trans relaxation time); one beating cycle lasts about
    3.4 units, a jump a few units, a contact about 0.065. The dynamics is integrated exactly
    between decisions by the event integrator of :mod:`lce_jump_env.physics` (DOP853, every light
    switch and contact located; tolerance 1e-8).

    ## Action Space

    ``Box(-1, 1, (d,), float32)``, ``d = 2`` for ``control="both"`` else 1, mapped to

    | control             | component | physical control                                |
    |---------------------|-----------|-------------------------------------------------|
    | ``intensity``       | 0         | ``I = I_nom + intensity_band * a``              |
    | ``painting_radius`` | 0         | ``R_p = R_p_nom + radius_band * a``             |
    | ``both``            | 0, 1      | intensity, then painting radius                 |

    Out-of-range actions are clipped to [-1, 1]; a NaN or infinite action raises ``ValueError``.
    The action is held for ``control_dt`` (``decision="fixed"``) or until the next maximum of
    ``r``, one beating cycle, one Poincare return (``decision="cycle"``; at most
    ``max_cycle_time``; the episode then starts at the first maximum of ``r`` after the
    warm-up, so every observation lies on the Poincare section).

    ## Observation Space

    ``Box(-10, 10, (6 + n_obs_apexes,), float32)``, a fresh array every step:

    | index   | observation                     | scaling ``(x - c) / s``  |
    |---------|---------------------------------|--------------------------|
    | 0       | height of the centre ``y``      | c = 2.5, s = 2.5         |
    | 1       | its velocity ``ydot``           | c = 0,   s = 3           |
    | 2       | radius ``r``                    | c = 1.1, s = 0.3         |
    | 3       | radial velocity ``rdot``        | c = 0,   s = 0.6         |
    | 4       | cis fraction ``phi``            | c = 0.15, s = 0.15       |
    | 5       | coating open (lit), 0 or 1      |                          |
    | 6 + j   | apex height ``h_(n-j)``, newest first | c = 3, s = 2       |

    The first six are the Markov state; the apex heights are the returns the periodic and
    chaotic rewards compare (default ``n_obs_apexes = max(4, 2 k)``). Values are clipped to the
    bounds (the attractors stay well inside); history slots not yet filled read 0.

    ## Rewards

    Set by ``task`` (see :mod:`lce_jump_env.tasks`, where each formula is documented); always
    three named terms, all in ``info``: ``reward_<main>`` summed over the apexes of the step,
    ``reward_ctrl = -w_ctrl mean(a^2) dt`` and ``reward_light = -w_light I tau_lit``.

    - ``"periodic"`` (default): ``exp(-|h_n - h_(n-k)| / sigma)`` per return; period ``k = 1``;
    - ``"chaotic"``: ``min(1, min_j |h_n - h_(n-j)| / sigma)`` per return;
    - ``"height"``: ``h_n`` per return, with the light cost ``w_light = 1``;
    - ``"target_height"``: ``exp(-|h_n - target| / sigma)`` per return.

    ``info["is_success"]`` (not for ``height``): the last ``window`` returns of the episode all
    met the task's tolerance.

    ## Starting State

    The default state ``(y, ydot, r, rdot, phi) = (1.5, 0, 1, 0, 0)`` with ``(y, ydot, r, rdot)``
    perturbed by ``init_noise * U(-1, 1)`` from ``np_random``, then a warm-up of ``warmup`` time
    units at the nominal control (60 by default, enough for the beating to reach its limit
    cycle; 500 for ``chaotic`` so that the jumping has settled on a periodic orbit). Parameters
    are the task's nominal set (``I = 0.51``, chaotic jumping; ``I = 0.44``, period 2, for
    ``chaotic``), uniformly randomised over ``param_ranges`` if given. ``reset(options=...)``
    takes ``"state"`` (exact; pass ``"warmup": 0`` to start there), ``"params"`` (a mapping of
    fields set exactly) and ``"warmup"``.

    ## Episode End

    Truncation by the time limit of the registration: ``max_episode_steps = 800`` at
    ``control_dt = 0.5`` (400 time units, about 108 jumps; 120 cycles for the ``cycle``
    variants). Pass a matching ``max_episode_steps`` to ``gymnasium.make`` when changing
    ``control_dt``. A numerical failure (non-finite state, step underflow, ``r <= 0``) terminates
    with ``info["sim_failed"] = True`` and ``info["sim_status"]``; the observation is then the
    last finite state, never NaN.

    ``info`` always has ``t``, ``n_apexes``, ``in_contact``, ``lit``, ``intensity``,
    ``painting_radius``, the reward terms and the running episode metrics
    ``episode_mean_apex_height``, ``episode_n_apexes``, ``episode_period`` (smallest period
    <= 16 of the latest returns within the task tolerance, 0 if none), so the final info of any
    episode carries them; ``apex_height`` and ``return_error`` when an apex occurred in the step.
    :meth:`episode_metrics` adds the 0-1 test ``K`` when the analysis module provides it.

    ## Arguments

    ```python
    >>> import gymnasium as gym
    >>> import lce_jump_env
    >>> env = gym.make("LCEBalloonJump-v0", control="both", task="periodic",
    ...                task_kwargs={"period": 2}, control_dt=0.5)
    >>> obs, info = env.reset(seed=0)
    >>> obs.shape, obs.dtype
    ((10,), dtype('float32'))

    ```

    - ``task`` (``"periodic"``): ``"periodic"``, ``"chaotic"``, ``"height"``, ``"target_height"``
      or a :class:`~lce_jump_env.tasks.Task`; ``task_kwargs`` its fields (``period``, ``sigma``,
      ``tol``, ``window``, ``w_main``, ``w_ctrl``, ``w_light``, ``lags``, ``target``).
    - ``control`` (``"intensity"``), ``intensity_band`` (0.05), ``radius_band`` (0.05).
    - ``decision`` (``"fixed"``), ``control_dt`` (0.5), ``max_cycle_time`` (20).
    - ``action_levels`` (0): 0 for the ``Box(-1, 1)`` action; ``n >= 2`` for a ``Discrete(n)``
      action (``MultiDiscrete([n, n])`` with ``control="both"``) whose level ``k`` is the
      normalised action ``-1 + 2 k / (n - 1)`` (for categorical policies, DQN, and the
      candidate levels of the planners: level ``k`` steps exactly like the float32 action
      ``np.linspace(-1, 1, n)[k]``).
    - ``params``: a mapping of :class:`~lce_jump_env.params.BalloonParams` fields over the
      task's nominal set; ``param_ranges``: ``{name: (low, high)}`` for domain randomisation.
    - ``init_noise`` (0.01), ``warmup`` (task default), ``n_obs_apexes``.
    - ``rtol``, ``atol`` (1e-8): integrator tolerances.
    - ``start_state`` (None): every episode starts from this state ``(y, ydot, r, rdot, phi)``
      instead of the default one, perturbed by ``start_noise * (1, 1, 0.3, 0, 0.15) * N(0, 1)``
      (``LCEBalloonJumpHold-v0`` / ``Capture-v0``: the h = 2.505 orbit's section state, 1e-3
      / 1e-2, no warm-up; with cycle decisions the episode starts at the next maximum of
      ``r``, one beat later).
    - Robustness (all off by default): ``obs_noise`` (0) adds Gaussian noise of that many
      observation scales to ``(y, ydot, r, rdot, phi)`` of every observation (1e-3: a thousandth
      of the scale ``s`` of the table above); ``observe_phi`` (True): when False, ``phi`` reads
      0 (a real balloon shows its height and radius, not its chemistry); ``param_jitter`` (0):
      at every reset each parameter of the plant is drawn within ``+- param_jitter`` (relative)
      of its nominal value, while controllers keep the nominal model. The noise has its own
      generator, drawn from ``np_random`` at reset, so episodes stay reproducible by seed.
    - ``render_mode``: ``"rgb_array"`` (``"human"`` through ``HumanRendering``, applied by
      ``gymnasium.make``); ``render_width``, ``render_height`` (256).

    ## Version History

    - v0: initial release.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, render_mode: str | None = None, render_width: int = 256,
                 render_height: int = 256, **kwargs: Any):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, "
                             f"got {render_mode!r} ('human' comes through gymnasium.make)")
        self.render_mode = render_mode
        self.render_width = int(render_width)
        self.render_height = int(render_height)
        EnvSettings.check_names(kwargs, type(self).__name__)
        self.settings = EnvSettings.from_kwargs(**kwargs)
        self.observation_space, self.action_space = self.settings.single_spaces()
        self._act_shape = (self.settings.act_dim,)
        self._core = BalloonBatch(1, self.settings)
        self._A0 = self._core.A[0]  # views of the one row
        self._OBS0 = self._core.OBS[0]
        self._nominal = self.settings.params
        self._has_reset = False

    def __setstate__(self, state: dict[str, Any]) -> None:
        # a pickle copies the views of the core's row: take them anew
        self.__dict__.update(state)
        self._A0 = self._core.A[0]
        self._OBS0 = self._core.OBS[0]

    # -------------------------------------------------------------- Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        super().reset(seed=seed)
        core = self._core
        s, pa, w = self.settings.draw_start(self.np_random, options, self._nominal)
        core.set_start(0, s, pa, w, self.settings.sensor_rng(self.np_random))
        core.JOB[0] = K.RESET
        core.run()
        core.reset_failed([0])
        self._has_reset = True
        return core.OBS[0].copy(), core.reset_info(0)

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self._has_reset:
            raise RuntimeError("call reset() before step()")
        core = self._core
        if (type(action) is np.ndarray and action.shape == self._act_shape
                and action.dtype.char in "fd" and not self.settings.action_levels):
            # the common case (an array from the action space): checked, copied and stepped
            # in one kernel call
            if not core.step_row0(action):
                raise ValueError(f"action must be finite, got {action.tolist()}")
        else:
            a = as_real_array(action, "action")
            if a.shape != self._act_shape:
                if a.size != self._act_shape[0]:
                    raise ValueError(f"action must have shape {self._act_shape}, got {a.shape}")
                a = a.reshape(self._act_shape)
            if not np.isfinite(a).all():
                raise ValueError(f"action must be finite, got {a.tolist()}")
            self._A0[:] = self.settings.action_values(a)
            core.JOB[0] = STEP
            core.run()
        info = core.step_info(0)
        terminated = "sim_failed" in info
        if terminated:
            self._has_reset = False
        return self._OBS0.copy(), core.REW.item(0), terminated, False, info

    def render(self) -> np.ndarray | None:
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        from .render import draw_frame

        c = self._core
        return draw_frame(c.S[0], c.P[0], bool(c.M[0, 0]), width=self.render_width,
                          height=self.render_height, t=float(c.T[0]),
                          intensity_range=self._intensity_range())

    def close(self) -> None:
        pass

    # -------------------------------------------------------------- extras
    def _intensity_range(self) -> tuple[float, float]:
        I0 = float(self._core.PB[0, K.I_])
        b = self.settings.intensity_band if self.settings.control != "painting_radius" else 0.0
        return (max(0.0, I0 - b), I0 + b)

    def set_params(self, params: BalloonParams | Mapping[str, float]) -> None:
        """Set the nominal parameters used from the next reset on (for ``env_method``).

        A mapping replaces the given fields of the current nominal set. The set must keep the
        controls physical over the action band (as for the vector envs): a ``ValueError``
        otherwise, and the nominal set stays as it was.
        """
        p = params if isinstance(params, BalloonParams) else self._nominal.replace(**dict(params))
        self._nominal = self.settings.check_nominal(p)

    @property
    def params(self) -> BalloonParams:
        """The nominal parameters of the current episode (the action moves I or R_p around them)."""
        return BalloonParams(*self._core.PB[0].tolist())

    @property
    def state(self) -> np.ndarray:
        """A copy of the physical state ``(y, ydot, r, rdot, phi)``."""
        return self._core.state(0)

    @property
    def core(self) -> BalloonBatch:
        """The env's batch core (one row): what planners copy to simulate candidates."""
        return self._core

    @property
    def sim_time(self) -> float:
        """Simulated time since the start of the episode (after the warm-up)."""
        return float(self._core.T[0])

    def apex_history(self) -> np.ndarray:
        """The apex heights of this episode so far (at most the last 96), oldest first."""
        return self._core.apex_history(0)

    def episode_metrics(self) -> dict[str, Any]:
        """Metrics of the episode so far: mean apex height, apexes, detected period, 0-1 test K.

        ``K`` is the Gottwald-Melbourne 0-1 test (:func:`lce_jump_env.analysis.zero_one_test`)
        of the last (at most 96) apex heights: near 1 chaotic, near 0 regular; NaN with fewer
        than 50 returns. It costs a few milliseconds, so it is not computed at every episode
        end.
        """
        return episode_metrics(self._core, 0)


def episode_metrics(core: BalloonBatch, k: int) -> dict[str, Any]:
    """The episode metrics of env ``k`` of ``core`` (see :meth:`LCEBalloonJumpEnv.episode_metrics`)."""
    return core.episode_metrics(k)
