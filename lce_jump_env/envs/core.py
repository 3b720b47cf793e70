"""The env core: the settings of the envs as small records by concern, and the env's constants.

:meth:`EnvSettings.from_kwargs` is the one facade from the flat constructor kwargs of the envs
(``gymnasium.make``'s) to the records: it validates every option once and puts it into exactly
one record field (:data:`OPTIONS`, flat name -> (record, field)):

- ``task`` (:class:`~.tasks.Task`): ``task`` and ``task_kwargs`` make the one record;
- ``actuator`` (:class:`ActuatorSettings`): ``control``, ``intensity_band``, ``radius_band``,
  ``action_levels``;
- ``decision`` (:class:`DecisionSettings`): ``decision`` (as ``mode``), ``control_dt``,
  ``max_cycle_time``, ``n_obs_apexes``, ``obs_mode``;
- ``start`` (:class:`StartSettings`): ``init_noise``, ``warmup``, ``start_state`` (as
  ``state``), ``start_noise`` (as ``noise``);
- ``sensor`` (:class:`~lce_jump_env.plant.SensorSettings`): ``obs_noise``, ``observe_phi``,
  ``event_jitter``;
- ``plant`` (:class:`~lce_jump_env.plant.PlantSettings`): ``params``, ``param_ranges``,
  ``param_jitter``, ``drift``;
- ``solver`` (:class:`~lce_jump_env.plant.SolverSettings`): ``rtol``, ``atol``.

The plant's records (sensor, plant, solver) are defined beside the plant
(:mod:`lce_jump_env.plant`); :func:`plant_config` builds the plant's one configuration record
(:class:`~lce_jump_env.plant.PlantConfig`, ``settings.plant_config``) from the records, and the
plant reads nothing else. Shared by the single env of :mod:`.env`, the vector envs of
:mod:`.vector` and the SB3 adapter of :mod:`.sb3`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, NamedTuple, Sequence

import numpy as np
from gymnasium import spaces

from .. import physics as K
from ..params import DEFAULT_STATE0, PARAM_NAMES, BalloonParams, as_options, as_state, check_number
from ..plant import (HIST_LEN, OBS_CLIP, PERIOD_MAX, PlantConfig, PlantSettings,
                     SensorSettings, SolverSettings)
from .orbit import OBS_MODES, ORBIT_CLIP, ORBIT_OBS_DIM, OrbitModel, check_orbit_settings
from .tasks import Task, make_task

__all__ = ["EnvSettings", "ActuatorSettings", "DecisionSettings", "StartSettings", "OPTIONS",
           "plant_config", "Episode", "plant_beats", "check_warmup", "CONTROLS", "DECISIONS",
           "ENV_RTOL", "ENV_ATOL", "START_NOISE_SCALE"]

CONTROLS = {"intensity": K.CTRL_INTENSITY, "painting_radius": K.CTRL_RADIUS, "both": K.CTRL_BOTH}
DECISIONS = {"fixed": K.DEC_FIXED, "cycle": K.DEC_CYCLE, "apex": K.DEC_APEX}

#: Event-integrator tolerance of the env. Looser than simulate()'s 1e-10 (twice as fast);
#: trajectories are deterministic at any tolerance, and the attractor statistics do not change.
ENV_RTOL = 1e-8
ENV_ATOL = 1e-8
_H_MAX = 0.5

STEP = K.STEP

#: relative sizes of ``start_noise`` on ``(y, ydot, r, rdot, phi)`` (``rdot`` stays on the section)
START_NOISE_SCALE = np.array([1.0, 1.0, 0.3, 0.0, 0.15])

# The bounds of the options (one validator per meaning, applied on every path that sets it).
#: a sensor noise as large as the observation's scale hides the state entirely
OBS_NOISE_MAX = 1.0
#: decisions and the longest decision, in time units: beyond 1e3 (about 300 beats) ``t + dt``
#: loses the integrator's step in rounding
TIME_MAX = 1e3
#: the finest decision step (the contact lasts about 0.065)
CONTROL_DT_MIN = 1e-3
#: the warm-up (the chaotic task's is 500)
WARMUP_MAX = 1e4
#: integrator tolerances: tighter than 1e-14 is below float64's resolution of the state, looser
#: than 1e-3 is no longer an integration of a chaotic flow
TOL_MIN, TOL_MAX = 1e-14, 1e-3
#: ``init_noise`` and ``start_noise`` (relative sizes): the default start and the orbit's
#: section state stay physical within 0.1
START_NOISE_MAX = 0.1
#: a discrete action's levels (the planners use 21)
LEVELS_MAX = 1001
#: ``event_jitter`` (time units): below the shortest decision (``C_MIN_CYCLE``), so a late
#: decision never passes the next event
EVENT_JITTER_MAX = 0.5
#: draws of a beating plant before ``param_jitter`` gives up
MAX_PLANT_DRAWS = 100
#: the check that a drawn plant beats: from its start, under its nominal light, a light
#: switch in the last ``BEAT_WINDOW`` of ``BEAT_CHECK_TIME`` (a plant whose beating dies does so
#: within about 12 time units of the start; a beat lasts 3.4)
BEAT_CHECK_TIME, BEAT_WINDOW = 40.0, 10.0


def _bounded(name: str, v: Any, low: float, high: float, *, strict: bool = False,
             why: str = "") -> float:
    """A number in ``[low, high]`` (``(low, high]`` with ``strict``): a ``ValueError`` naming
    the option, its range and why otherwise."""
    x = check_number(name, v, low=low, strict=strict)
    if x > high:
        raise ValueError(f"{name} must be <= {high:g}, got {v!r}" + (f" ({why})" if why else ""))
    return x


def check_warmup(v: Any, name: str = "warmup") -> float:
    """The warm-up in time units, in ``[0, WARMUP_MAX]``."""
    return _bounded(name, v, 0.0, WARMUP_MAX, why="the chaotic task settles in 500")


def _pos(name: str, v: Any, *, strict: bool = True, allow_none: bool = False) -> float | None:
    """A number ``> 0`` (``>= 0`` unless ``strict``), or ``None`` where allowed
    (:func:`lce_jump_env.params.check_number` names the problem)."""
    if v is None and allow_none:
        return None
    return check_number(name, v, low=0.0, strict=strict)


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


class Episode(NamedTuple):
    """What a reset draws (:meth:`EnvSettings.draw_episode`): the start state, the plant's
    parameter array, the warm-up, how many plants were drawn, the drift of ``(I, E)`` reached
    at the end (None: no drift) and the sensor's generator (None: none)."""

    state: np.ndarray
    params: np.ndarray
    warmup: float
    draws: int
    drift: np.ndarray | None
    sensor_rng: np.random.Generator | None


def plant_beats(params: np.ndarray, state: np.ndarray, solver: SolverSettings) -> bool:
    """Whether the plant of ``params`` beats from ``state`` under its nominal light: a light
    switch in the last :data:`BEAT_WINDOW` of :data:`BEAT_CHECK_TIME` (the beating of ``r`` and
    ``phi`` does not depend on the jumping; about a millisecond at the env's tolerances,
    ``solver``)."""
    from ..simulate import SimulationError, simulate

    try:
        tr = simulate(BalloonParams(*np.asarray(params).tolist()), BEAT_CHECK_TIME,
                      state0=state, events_only=True, rtol=solver.rtol, atol=solver.atol)
    except SimulationError:
        return False
    ev = tr.events
    sw = ev[(ev[:, 0] == K.LIGHT_ON) | (ev[:, 0] == K.LIGHT_OFF), 1]
    return bool(sw.size) and sw[-1] > BEAT_CHECK_TIME - BEAT_WINDOW


@dataclass(frozen=True)
class ActuatorSettings:
    """What the agent moves and how far: the controlled input (``"intensity"``,
    ``"painting_radius"`` or ``"both"``), the half-widths of the bands around the nominal
    values (``I = I_nom + intensity_band * a``, ``R_p = R_p_nom + radius_band * a``) and the
    levels of a discrete action (0: a continuous ``Box(-1, 1)`` action)."""

    control: str
    intensity_band: float
    radius_band: float
    action_levels: int

    @property
    def act_dim(self) -> int:
        """Controls per action: 2 for ``control="both"``, else 1."""
        return 2 if self.control == "both" else 1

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


@dataclass(frozen=True)
class DecisionSettings:
    """When the agent decides and what it is shown: the decision ``mode`` (``"fixed"``: every
    ``control_dt``; ``"cycle"``: at every maximum of ``r``; ``"apex"``: at every apex), the
    longest decision of the event modes, and the apex heights in the observation; ``obs_mode``
    ``"orbit"`` shows the agent the period-1 orbit's coordinates instead
    (:mod:`.orbit`)."""

    mode: str
    control_dt: float
    max_cycle_time: float
    n_obs_apexes: int
    obs_mode: str = "state"

    @property
    def obs_dim(self) -> int:
        """Length of an observation: the state columns and the apex heights."""
        return K.N_OBS_STATE + self.n_obs_apexes


@dataclass(frozen=True)
class StartSettings:
    """Where an episode starts, one knob per start:

    - without ``state``: the default state with ``(y, ydot, r, rdot)`` perturbed by
      ``init_noise * U(-1, 1)`` (the default start);
    - with ``state`` (the ``start_state`` option): that state perturbed by ``noise * (1, 1, 0.3,
      0, 0.15) * N(0, 1)`` (the ``start_noise`` option; a given start, e.g. an orbit's section
      state);
    - then ``warmup`` time units at the nominal control.

    ``reset(options={"state": ...})`` overrides both for one episode, exactly.
    """

    init_noise: float
    warmup: float
    state: tuple[float, ...] | None
    noise: float


#: the facade's table: every flat option of the envs (the keywords of
#: :meth:`EnvSettings.from_kwargs`) -> (record, field) of :class:`EnvSettings`; ``task`` and
#: ``task_kwargs`` make the task record together (field None: the record itself)
OPTIONS: dict[str, tuple[str, str | None]] = {
    "task": ("task", None),
    "task_kwargs": ("task", None),
    "control": ("actuator", "control"),
    "intensity_band": ("actuator", "intensity_band"),
    "radius_band": ("actuator", "radius_band"),
    "action_levels": ("actuator", "action_levels"),
    "decision": ("decision", "mode"),
    "control_dt": ("decision", "control_dt"),
    "max_cycle_time": ("decision", "max_cycle_time"),
    "n_obs_apexes": ("decision", "n_obs_apexes"),
    "obs_mode": ("decision", "obs_mode"),
    "init_noise": ("start", "init_noise"),
    "warmup": ("start", "warmup"),
    "start_state": ("start", "state"),
    "start_noise": ("start", "noise"),
    "obs_noise": ("sensor", "obs_noise"),
    "observe_phi": ("sensor", "observe_phi"),
    "event_jitter": ("sensor", "event_jitter"),
    "params": ("plant", "params"),
    "param_ranges": ("plant", "param_ranges"),
    "param_jitter": ("plant", "param_jitter"),
    "drift": ("plant", "drift"),
    "rtol": ("solver", "rtol"),
    "atol": ("solver", "atol"),
}


def plant_config(task: Task, actuator: ActuatorSettings, decision: DecisionSettings,
                 sensor: SensorSettings, plant: PlantSettings, solver: SolverSettings
                 ) -> PlantConfig:
    """The plant's configuration record of an env's settings: its own records, and the
    kernel's constants of the task, the actuator, the decisions and the solver."""
    cfg = np.zeros(K.N_CFG)
    cfg[K.C_DT] = decision.control_dt
    cfg[K.C_MAX_CYCLE] = decision.max_cycle_time
    cfg[K.C_MIN_CYCLE] = 0.5  # a beating cycle lasts ~3.4: a later maximum of r is the next one
    cfg[K.C_RTOL] = solver.rtol
    cfg[K.C_ATOL] = solver.atol
    cfg[K.C_HMAX] = _H_MAX
    cfg[K.C_I_BAND] = actuator.intensity_band
    cfg[K.C_RP_BAND] = actuator.radius_band
    cfg[K.C_OBS_CLIP] = OBS_CLIP
    cfg[K.C_PERIOD_ATOL] = getattr(task, "tol", 0.02)
    icfg = np.zeros(K.N_ICFG, dtype=np.int64)
    icfg[K.I_CONTROL] = CONTROLS[actuator.control]
    icfg[K.I_DECISION] = DECISIONS[decision.mode]
    icfg[K.I_MAX_STEPS] = 1_000_000
    icfg[K.I_N_OBS_APEX] = decision.n_obs_apexes
    icfg[K.I_PERIOD_MAX] = PERIOD_MAX
    return PlantConfig(plant=plant, sensor=sensor, solver=solver,
                       term_names=tuple(task.term_names), has_success=bool(task.has_success),
                       cfg=cfg, icfg=icfg, task_array=task.as_array())


@dataclass(frozen=True)
class EnvSettings:
    """The validated configuration of an env (shared by every env of a batch), as records by
    concern (see :mod:`.core`); built by :meth:`from_kwargs` from the constructor kwargs of
    :class:`LCEBalloonJumpEnv` (see there for their meaning).

    ``plant_config`` is the plant's configuration (:func:`plant_config` of the records): what
    :class:`~lce_jump_env.plant.BalloonBatch` reads.
    """

    task: Task
    actuator: ActuatorSettings
    decision: DecisionSettings
    start: StartSettings
    sensor: SensorSettings
    plant: PlantSettings
    solver: SolverSettings

    plant_config: PlantConfig = field(init=False, repr=False, compare=False)
    #: the period-1 orbit's section LQR of ``obs_mode="orbit"`` and the periodic task's
    #: ``dense`` reward (:mod:`.orbit`; None without either)
    orbit: OrbitModel | None = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "plant_config", plant_config(
            self.task, self.actuator, self.decision, self.sensor, self.plant, self.solver))
        orbit = None
        for what, on in ((f"obs_mode={self.decision.obs_mode!r}",
                          self.decision.obs_mode != "state"),
                         ("task_kwargs dense", self.dense > 0)):
            if on:
                orbit = check_orbit_settings(
                    what, self.decision.mode, self.actuator.control,
                    self.actuator.intensity_band, self.plant.params,
                    self.plant.param_ranges, BalloonParams(**self.task.default_params))
        object.__setattr__(self, "orbit", orbit)

    @property
    def dense(self) -> float:
        """The periodic task's ``dense`` (0: the returns' reward)."""
        return float(getattr(self.task, "dense", 0.0))

    @property
    def obs_dim(self) -> int:
        """Length of the agent's observation: the env's (:attr:`DecisionSettings.obs_dim`) or,
        with ``obs_mode="orbit"``, the orbit's coordinates (``"orbit_state"``: and the env's).
        """
        mode = self.decision.obs_mode
        if mode == "state":
            return self.decision.obs_dim
        return ORBIT_OBS_DIM + (self.decision.obs_dim if mode == "orbit_state" else 0)

    def option(self, name: str) -> Any:
        """The value of the flat option ``name`` (:data:`OPTIONS`) in its record (the task
        record for ``task`` and ``task_kwargs``)."""
        if name not in OPTIONS:
            raise KeyError(f"unknown option {name!r}; valid: {list(OPTIONS)}")
        rec, fld = OPTIONS[name]
        r = getattr(self, rec)
        return r if fld is None else getattr(r, fld)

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
        event_jitter: float = 0.0,
        drift: float = 0.0,
        obs_mode: str = "state",
    ) -> "EnvSettings":
        """The settings of the flat options (the one facade: every option goes into one record
        field, :data:`OPTIONS`); a ``ValueError`` or ``TypeError`` names a bad option."""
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
        dr = _pos("drift", drift, strict=False)
        if dr >= 0.5:
            raise ValueError(f"drift is the largest relative drift of the lamp's intensity and "
                             f"the substrate's stiffness over an episode (0.02 = 2 %); it must "
                             f"be < 0.5, got {drift!r}")
        s0 = None if start_state is None else tuple(as_state(start_state).tolist())
        s_noise = _bounded("start_noise", start_noise, 0.0, START_NOISE_MAX,
                           why="a relative size; the orbit's section state stays physical "
                               "within 0.1 (LCEBalloonJumpCapture-v0 uses 0.01)")
        if s_noise > 0 and s0 is None:
            raise ValueError("start_noise perturbs start_state: pass start_state too")
        levels = check_number("action_levels", action_levels, integer=True, low=0)
        if levels == 1 or levels > LEVELS_MAX:
            raise ValueError(f"action_levels must be 0 (a continuous Box action) or in [2, "
                             f"{LEVELS_MAX}] (a Discrete action over that many evenly spaced "
                             f"levels of the band), got {action_levels!r}")
        ej = _bounded("event_jitter", event_jitter, 0.0, EVENT_JITTER_MAX,
                      why="time units after the event; the shortest decision lasts 0.5")
        if ej > 0 and decision not in ("cycle", "apex"):
            raise ValueError(f"event_jitter delays the decisions taken at events: it needs "
                             f"decision='cycle' or 'apex', not {decision!r}")
        if obs_mode not in OBS_MODES:
            raise ValueError(f"unknown obs_mode {obs_mode!r}; expected one of {list(OBS_MODES)} "
                             f"('orbit': the period-1 orbit's coordinates, with decision='cycle' "
                             f"or 'apex')")
        if t.lag >= HIST_LEN:
            raise ValueError(f"the task looks back {t.lag} returns; at most {HIST_LEN - 1} are kept")
        act = ActuatorSettings(control=control, intensity_band=ib, radius_band=rb,
                               action_levels=levels)
        dec = DecisionSettings(
            mode=decision,
            control_dt=_bounded("control_dt", control_dt, CONTROL_DT_MIN, TIME_MAX,
                                why="time units; an episode lasts 400"),
            max_cycle_time=_bounded("max_cycle_time", max_cycle_time, 0.0, TIME_MAX,
                                    strict=True, why="time units; a beat lasts 3.4"),
            n_obs_apexes=int(n_obs_apexes), obs_mode=obs_mode)
        start = StartSettings(
            init_noise=_bounded("init_noise", init_noise, 0.0, START_NOISE_MAX,
                                why="the default start stays physical within 0.1; 0.01 is the "
                                    "default"),
            warmup=check_warmup(t.default_warmup if warmup is None else warmup),
            state=s0, noise=s_noise)
        solver = SolverSettings(
            rtol=_bounded("rtol", rtol, TOL_MIN, TOL_MAX, why="the env's default is 1e-8"),
            atol=_bounded("atol", atol, TOL_MIN, TOL_MAX, why="the env's default is 1e-8"))
        sensor = SensorSettings(
            obs_noise=_bounded("obs_noise", obs_noise, 0.0, OBS_NOISE_MAX,
                               why="in observation scales; 1e-3 is a thousandth of the scale"),
            observe_phi=bool(observe_phi), event_jitter=ej)
        plant = PlantSettings(params=p, param_ranges=ranges, param_jitter=jit, drift=dr)
        if dr > 0:  # both ends of the drift must keep the controls physical
            for sign in (-1.0, 1.0):
                act.check_nominal(p.replace(I=p.I * (1 + sign * dr), E=p.E * (1 + sign * dr)))
        return cls(task=t, actuator=act, decision=dec, start=start, sensor=sensor, plant=plant,
                   solver=solver)

    def single_spaces(self) -> tuple[spaces.Box, spaces.Space]:
        """``(observation_space, action_space)`` of one env: a ``Box(-1, 1)`` action, or with
        ``action_levels = n`` a ``Discrete(n)`` (``MultiDiscrete([n, n])`` for ``control =
        'both'``)."""
        clip = OBS_CLIP if self.decision.obs_mode == "state" else max(OBS_CLIP, ORBIT_CLIP)
        obs = spaces.Box(-clip, clip, (self.obs_dim,), np.float32)
        n = self.actuator.action_levels
        act_dim = self.actuator.act_dim
        if not n:
            return obs, spaces.Box(-1.0, 1.0, (act_dim,), np.float32)
        if act_dim == 1:
            return obs, spaces.Discrete(n)
        return obs, spaces.MultiDiscrete([n] * act_dim)

    def draw_start(self, rng: np.random.Generator, options: Mapping[str, Any] | None,
                   params: BalloonParams | None = None
                   ) -> tuple[np.ndarray, np.ndarray, float]:
        """Draw the start of an episode: ``(state, parameter array, warm-up)``.

        ``params`` (default the nominal set ``plant.params``) is randomised over
        ``plant.param_ranges`` (names in sorted order, one uniform draw each), then
        ``options["params"]`` set fields exactly (checked as every nominal set is:
        :meth:`ActuatorSettings.check_nominal`). The state is :data:`DEFAULT_STATE0` with ``(y,
        ydot, r, rdot)`` perturbed by ``start.init_noise * U(-1, 1)``, or exactly
        ``options["state"]``, or ``start.state`` perturbed by ``start.noise`` (a draw that
        leaves the physical states, :func:`~lce_jump_env.params.as_state`, is drawn again).
        With ``plant.param_jitter``, every parameter is then multiplied by ``1 + param_jitter
        * U(-1, 1)`` (the plant differs from the nominal model that controllers know).
        """
        opts = as_options(options)
        unknown = sorted(set(opts) - {"state", "params", "warmup"})
        if unknown:
            raise ValueError(f"unknown reset options {unknown}; expected 'state', 'params', 'warmup'")
        plant, start = self.plant, self.start
        p = params if params is not None else plant.params
        if plant.param_ranges:
            draws = {n: float(rng.uniform(lo, hi)) for n, (lo, hi) in plant.param_ranges.items()}
            p = p.replace(**draws)
        if opts.get("params") is not None:
            over = opts["params"]
            if isinstance(over, BalloonParams):
                p = over
            elif isinstance(over, Mapping):
                p = p.replace(**dict(over))
            else:
                raise TypeError(f"options['params'] must be a mapping or BalloonParams, got {over!r}")
            p = self.actuator.check_nominal(p)
        noise = rng.uniform(-1.0, 1.0, 4)
        if plant.param_jitter > 0:  # the plant differs from the nominal model (mismatch)
            pa = p.as_array() * (1.0 + plant.param_jitter
                                 * rng.uniform(-1.0, 1.0, len(PARAM_NAMES)))
            p = BalloonParams(*pa.tolist())
        if opts.get("state") is not None:
            s = as_state(opts["state"])
        elif start.state is not None:  # a given start, perturbed by start.noise
            s0 = np.array(start.state, dtype=np.float64)
            s = s0.copy()
            if start.noise > 0:
                for _ in range(MAX_PLANT_DRAWS):
                    s = s0 + (start.noise * START_NOISE_SCALE * rng.standard_normal(5))
                    s[0] = max(s[0], 0.0)
                    try:
                        as_state(s)
                        break
                    except ValueError:
                        continue
                else:
                    raise ValueError(f"start_noise = {start.noise:g}: {MAX_PLANT_DRAWS} "
                                     f"draws around start_state left the physical states; "
                                     f"use a smaller start_noise")
        else:
            s = np.array(DEFAULT_STATE0, dtype=np.float64)
            s[:4] += start.init_noise * noise
        w = start.warmup if opts.get("warmup") is None else check_warmup(opts["warmup"],
                                                                          "options['warmup']")
        return s, p.as_array(), w

    def draw_episode(self, rng: np.random.Generator, options: Mapping[str, Any] | None,
                     params: BalloonParams | None = None) -> "Episode":
        """Everything an episode draws from the env's generator ``rng``, in this order: the
        start (:meth:`draw_start`; with ``param_jitter`` drawn again until the plant beats,
        :func:`plant_beats`), the drift of the plant (``drift``) and the sensor's generator
        (:meth:`sensor_rng`). Without these options nothing more is drawn than the start."""
        s, pa, w = self.draw_start(rng, options, params)
        draws = 1
        jitter = self.plant.param_jitter
        if jitter > 0:
            while not plant_beats(pa, s, self.solver):
                if draws >= MAX_PLANT_DRAWS:
                    raise ValueError(
                        f"param_jitter = {jitter:g}: none of {draws} plants drawn "
                        f"around {dict(zip(PARAM_NAMES, (params or self.plant.params)))} beats "
                        f"under its nominal light from the episode's start {s.tolist()}; use a "
                        f"smaller param_jitter, nominal parameters in the beating regime, or a "
                        f"start that beats (a balloon at rest below R_p never does)")
                s, pa, w = self.draw_start(rng, options, params)
                draws += 1
        drift = None
        if self.plant.drift > 0:
            drift = self.plant.drift * rng.uniform(-1.0, 1.0, 2)
        return Episode(s, pa, w, draws, drift, self.sensor_rng(rng))

    def sensor_rng(self, rng: np.random.Generator) -> np.random.Generator | None:
        """The generator of an episode's sensor noise and late decisions, drawn from the env's
        ``rng`` after :meth:`draw_start` (``None`` without ``obs_noise`` and ``event_jitter``,
        so those episodes draw nothing)."""
        if self.sensor.obs_noise <= 0 and self.sensor.event_jitter <= 0:
            return None
        return np.random.default_rng(int(rng.integers(2**63)))
