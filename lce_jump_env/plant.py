"""``BalloonBatch``: the public plant model of the balloon envs (a batch of envs and its kernel).

Every caller that steps the physics of the envs does it through this one class: the single env
(a batch of one), the vector envs, the SB3 adapter, and every controller or planner of
``agents/`` (dm_control's ``Physics`` is the model: named readouts, state get/set, copies).

- state get/set: :meth:`BalloonBatch.snapshot` (the truth, or ``sensed=True``: what a planner
  may know), :meth:`~BalloonBatch.restore`, :meth:`~BalloonBatch.set_state`,
  :meth:`~BalloonBatch.set_section_state`;
- copies: :meth:`~BalloonBatch.clone` (``k`` copies of some rows, e.g. one per candidate
  action);
- stepping: :meth:`~BalloonBatch.step` (one decision of some rows, the others left alone);
- readouts: ``y``, ``ydot``, ``r``, ``rdot``, ``phi``, ``t``, ``status``, ``ok``, ``reward``,
  :meth:`~BalloonBatch.states`, :meth:`~BalloonBatch.section_state`,
  :meth:`~BalloonBatch.apex_history`, :meth:`~BalloonBatch.recent_apexes`,
  :meth:`~BalloonBatch.apex_count`.

The raw arrays (``S``, ``M``, ``T``, ..., the kernel's calling convention) stay attributes for
the env front ends of this package; code outside it uses the methods above.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from . import physics as K
from .params import DEFAULT_STATE0, PARAM_NAMES, BalloonParams
from .series import detect_period, zero_one_test
from .simulate import SimulationError

__all__ = ["BalloonBatch", "PlantConfig", "PlantSettings", "SensorSettings", "SolverSettings",
           "STATE_ARRAYS", "SECTION_IDX", "SECTION_COLUMNS", "section_columns",
           "HIST_LEN", "OBS_CENTER", "OBS_SCALE",
           "OBS_CLIP", "OBS_NAMES", "OK", "STATUS_NAMES", "plant_of"]

#: apex heights kept per env (room for the running period detection up to 16)
HIST_LEN = 96
#: event buffer rows per env and integrator call
EV_ROWS = 64
#: the longest period the running period detection looks for
PERIOD_MAX = 16
#: the time over which ``drift`` reaches its full size (the default episode; held after it)
DRIFT_TIME = 400.0

# Observation scaling: (value - centre) / scale for y, ydot, r, rdot, phi, lit, apex height.
# Chosen from the attractors of I in [0.4, 0.6]: the scaled values stay within about [-2, 4].
OBS_CENTER = np.array([2.5, 0.0, 1.1, 0.0, 0.15, 0.0, 3.0])
OBS_SCALE = np.array([2.5, 3.0, 0.3, 0.6, 0.15, 1.0, 2.0])
OBS_NAMES = ("y", "ydot", "r", "rdot", "phi", "lit")
OBS_CLIP = 10.0

#: every array of :class:`BalloonBatch` that defines an env's future (not the outputs OBS, REW, ...)
STATE_ARRAYS = ("S", "M", "T", "H", "P", "PB", "W", "HIST", "CNT", "ACC")
#: the columns ``(y, ydot, r, phi)`` of the state (and of the observation) that define a point
#: of the Poincare section at a maximum of ``r`` (where ``rdot = 0``)
SECTION_IDX = [0, 1, 2, 4]
#: decision mode -> (the columns of ``(y, ydot, r, rdot, phi)`` that are the section state, the
#: column that is zero on the section): at a maximum of ``r`` (``decision="cycle"``) and at an
#: apex of a jump (``decision="apex"``)
SECTION_COLUMNS = {"cycle": ((0, 1, 2, 4), 3), "apex": ((0, 2, 3, 4), 1)}


def section_columns(decision: str, who: str = "a section model") -> list[int]:
    """The state (and observation) columns of the section state of a ``decision`` mode; a
    ``ValueError`` naming the modes that have a section otherwise."""
    if decision not in SECTION_COLUMNS:
        raise ValueError(f"{who} needs decision='cycle' (one decision per maximum of r) or "
                         f"decision='apex' (one per apex of a jump), not {decision!r}")
    return list(SECTION_COLUMNS[decision][0])
#: the name of each decision mode's kernel code
_DECISION_NAMES = {K.DEC_FIXED: "fixed", K.DEC_CYCLE: "cycle", K.DEC_APEX: "apex"}
#: the status of a row whose last job ran without a numerical failure
OK = K.OK
#: the name of every status code (``STATUS_NAMES[batch.status[i]]``)
STATUS_NAMES = K.STATUS_NAMES

# the kernel's layout constants read at every step (module globals: no attribute look-ups)
D_T, D_NAPEX, D_CONTACT, D_LIT, D_I, D_RP = K.D_T, K.D_NAPEX, K.D_CONTACT, K.D_LIT, K.D_I, K.D_RP
D_APEX, D_ERR, D_SUCCESS, D_STATUS = K.D_APEX, K.D_ERR, K.D_SUCCESS, K.D_STATUS
K_NEP, K_PERIOD, A_SUM_H = K.K_NEP, K.K_PERIOD, K.A_SUM_H
# offsets in the list of a row's columns FB_ACC:FB_HIST (step_info) and of its int block
_TR = K.FB_TERMS - K.FB_ACC
_D = K.FB_DIAG - K.FB_ACC
_C_NEP = K.IB_CNT + K_NEP
_C_PERIOD = K.IB_CNT + K_PERIOD
assert K.FB_ACC + A_SUM_H == K.FB_ACC and K.FB_DIAG + K.N_DIAG == K.FB_HIST

#: the attributes of BalloonBatch that are views of its blocks
_VIEWS = ("JOB", "M", "CNT", "S", "T", "H", "P", "PB", "W", "ACC", "REW", "TERMS", "DIAG", "HIST",
          "A")

#: the action of serial_run_blocks that steps no row (float32, as the action space's: the reset
#: and the step of the single env are then one compiled kernel)
_NO_ACTION = np.empty(0, dtype=np.float32)

Rows = Any  # an index array, a boolean mask or a slice of the rows; None: all


def plant_of(env: Any, what: str = "this controller") -> "BalloonBatch":
    """The :class:`BalloonBatch` of a balloon env (``gymnasium.make``, wrappers allowed) or of
    its vector env (``gymnasium.make_vec(..., vectorization_mode="vector_entry_point")``)."""
    core = getattr(getattr(env, "unwrapped", env), "core", None)
    if not isinstance(core, BalloonBatch):
        raise TypeError(f"{what} needs an LCEBalloonJump env (gym.make) or its vector env "
                        "(gym.make_vec(..., vectorization_mode='vector_entry_point'))")
    return core


@dataclass(frozen=True)
class PlantSettings:
    """The plant's parameters: the nominal set and how the episodes' plants vary around it.

    Attributes
    ----------
    params : BalloonParams
        The nominal parameters (what a controller knows).
    param_ranges : dict
        ``{name: (low, high)}``: each episode's nominal value of ``name`` drawn uniformly in
        the range (domain randomisation; the drawn set is the nominal one a controller knows).
    param_jitter : float
        Relative half-width of the hidden mismatch: each episode's plant multiplies every
        parameter by ``1 + param_jitter * U(-1, 1)`` (a controller keeps the nominal model).
    drift : float
        Largest relative drift of the lamp's intensity and the substrate's stiffness over
        :data:`DRIFT_TIME` (hidden from a controller).
    """

    params: BalloonParams
    param_ranges: dict[str, tuple[float, float]]
    param_jitter: float
    drift: float


@dataclass(frozen=True)
class SensorSettings:
    """What the plant's sensor reports and how faithfully.

    Attributes
    ----------
    obs_noise : float
        Gaussian noise, in observation scales, on ``(y, ydot, r, rdot, phi)`` and on every apex
        height as it is recorded.
    observe_phi : bool
        Whether ``phi`` is observed (else it reads 0, its scaled centre).
    event_jitter : float
        Time units by which an event-triggered decision comes late, ``U(0, event_jitter)``.
    """

    obs_noise: float
    observe_phi: bool
    event_jitter: float

    @property
    def disturbed(self) -> bool:
        """Whether the observation is disturbed (sensor noise or an unobserved ``phi``)."""
        return self.obs_noise > 0 or not self.observe_phi


@dataclass(frozen=True)
class SolverSettings:
    """The event integrator's tolerances (relative, absolute)."""

    rtol: float
    atol: float


@dataclass(frozen=True, eq=False)
class PlantConfig:
    """Everything a :class:`BalloonBatch` reads: the plant's own records and the constants
    of its kernel. The envs build it once from their settings
    (``lce_jump_env.envs.core.plant_config``, ``env.settings.plant_config``).

    Attributes
    ----------
    plant, sensor, solver : PlantSettings, SensorSettings, SolverSettings
        The plant's parameters, its sensor and the integrator's tolerances (written into
        ``cfg``).
    term_names : tuple of str
        The ``info`` keys of the task's three reward terms.
    has_success : bool
        Whether the task defines ``is_success``.
    cfg, icfg, task_array : numpy.ndarray
        The kernel's float and int constants and the task vector (:mod:`lce_jump_env.physics`);
        the decision mode, the controls and the observation's length are read off them.
    """

    plant: PlantSettings
    sensor: SensorSettings
    solver: SolverSettings
    term_names: tuple[str, ...]
    has_success: bool
    cfg: np.ndarray
    icfg: np.ndarray
    task_array: np.ndarray

    @property
    def decision(self) -> str:
        """The decision mode (``"fixed"``, ``"cycle"`` or ``"apex"``): where a step ends."""
        return _DECISION_NAMES[int(self.icfg[K.I_DECISION])]

    @property
    def act_dim(self) -> int:
        """Controls per action (2 with both the intensity and the painting radius)."""
        return 2 if self.icfg[K.I_CONTROL] == K.CTRL_BOTH else 1

    @property
    def n_obs_apexes(self) -> int:
        """Apex heights in the observation."""
        return int(self.icfg[K.I_N_OBS_APEX])

    @property
    def obs_dim(self) -> int:
        """Length of an observation: the state columns and the apex heights."""
        return K.N_OBS_STATE + self.n_obs_apexes

    @property
    def period_tol(self) -> float:
        """Tolerance of the running period detection (the task's)."""
        return float(self.cfg[K.C_PERIOD_ATOL])


class BalloonBatch:
    """The state of ``n`` balloon envs and the kernel call that advances them (no Gymnasium API).

    Parameters
    ----------
    n : int
        Rows (envs) of the batch.
    config : PlantConfig
        The configuration shared by every row (an env's ``env.settings.plant_config``, a
        batch's ``plant.config``).
    parallel : bool or None
        Spread the rows over the cores (default: when ``n >= 8``); results are the same.

    A planner copies the env's batch and steps the copies::

        plant = lce_jump_env.plant_of(venv)                 # the env's own batch
        sim = plant.clone([0], 21, sensed=True)             # 21 copies of row 0, as sensed
        sim.step(np.linspace(-1, 1, 21, dtype=np.float32))  # one decision each
        x_next, ok = sim.section_state(), sim.ok

    Arrays, one row per env (the kernel's calling convention, for this package's env front
    ends): state ``S`` (n, 5), modes ``M`` (n, 2), time ``T``, step proposal ``H``, current and
    nominal parameters ``P``/``PB`` (n, 11), apex history ``HIST``, counters ``CNT``/``ACC``,
    and the outputs ``OBS`` (float32), ``REW``, ``TERMS``, ``DIAG``.
    """

    OK = OK
    STATUS_NAMES = STATUS_NAMES

    def __init__(self, n: int, config: PlantConfig, parallel: bool | None = None):
        if not isinstance(config, PlantConfig):
            raise TypeError(f"BalloonBatch is configured by a PlantConfig (an env's "
                            f"settings.plant_config, a batch's config), got "
                            f"{type(config).__name__}")
        self.n = n
        self.config = config
        self.parallel = n >= 8 if parallel is None else bool(parallel)
        act = config.act_dim
        # the per-env arrays are views of two blocks (and the constants of one vector), which
        # the kernel takes in one call of a few arguments (physics.serial_run_blocks)
        self._FB = np.zeros((n, K.FB_HIST + HIST_LEN + act))
        self._IB = np.zeros((n, K.N_IB), dtype=np.int64)
        cf = np.concatenate([config.cfg, config.task_array, OBS_CENTER, OBS_SCALE])
        assert cf.shape == (K.N_CF,)
        self._CF = cf
        self._icfg = config.icfg
        self._bind()
        self.S[:] = np.array(DEFAULT_STATE0, dtype=np.float64)
        self.H[:] = 1e-3
        pa = config.plant.params.as_array()
        self.P[:] = pa
        self.PB[:] = pa
        self.EV = np.zeros((n, EV_ROWS, K.N_EV_COLS))
        self.OBS = np.zeros((n, config.obs_dim), dtype=np.float32)
        # sensor: the noise on the observed state and on every recorded apex height (physical
        # units; HNOISE is aligned with the ring buffer HIST) and its generators
        self.NOISE = np.zeros((n, 5))
        self.HNOISE = np.zeros((n, HIST_LEN))
        self._nseen = np.zeros(n, dtype=np.int64)
        self.sensor_rngs: list[np.random.Generator | None] = [None] * n
        self._noisy = np.zeros(n, dtype=bool)
        self._disturbed = config.sensor.disturbed
        # the plant's slow drift (the episode's plant parameters and the relative drift of the
        # lamp's intensity and of the substrate's stiffness reached at DRIFT_TIME), and the
        # late decisions of event_jitter
        self.PLANT = self.PB.copy()
        self.DRIFT = np.zeros((n, 2))
        self._drifting = config.plant.drift > 0
        self._jittered = config.sensor.event_jitter > 0
        #: the ``info`` keys of the task's three reward terms, and whether it has ``is_success``
        self.term_names = config.term_names
        self.has_success = config.has_success

    @property
    def blocks(self) -> tuple[np.ndarray, np.ndarray]:
        """The float and int blocks whose views the per-env arrays are (columns
        ``physics.FB_*`` and ``physics.IB_*``), for the package's kernels."""
        return self._FB, self._IB

    def _bind(self) -> None:
        """The named views of the blocks (after a construction or an unpickling)."""
        FB, IB = self._FB, self._IB
        h1 = K.FB_HIST + HIST_LEN
        self.JOB = IB[:, K.IB_JOB]
        self.M = IB[:, K.IB_M:K.IB_M + 2]
        self.CNT = IB[:, K.IB_CNT:K.IB_CNT + K.N_CNT]
        self.S = FB[:, K.FB_S:K.FB_S + 5]
        self.T = FB[:, K.FB_T]
        self.H = FB[:, K.FB_H]
        self.P = FB[:, K.FB_P:K.FB_P + 11]
        self.PB = FB[:, K.FB_PB:K.FB_PB + 11]
        self.W = FB[:, K.FB_W]
        self.ACC = FB[:, K.FB_ACC:K.FB_ACC + K.N_ACC]
        self.REW = FB[:, K.FB_REW]
        self.TERMS = FB[:, K.FB_TERMS:K.FB_TERMS + K.N_TERMS]
        self.DIAG = FB[:, K.FB_DIAG:K.FB_DIAG + K.N_DIAG]
        self.HIST = FB[:, K.FB_HIST:h1]
        self.A = FB[:, h1:]

    def __getstate__(self) -> dict[str, Any]:
        return {k: v for k, v in self.__dict__.items() if k not in _VIEWS}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._bind()

    def run(self) -> None:
        """Run the job in ``JOB`` (skip, step with ``A``, reset) of every env in one call."""
        if self._drifting:
            self._drift(self.JOB == K.STEP)
        if self.parallel:
            K.batch_run_blocks(self._IB, self._FB, self.EV, self.OBS, self._CF, self._icfg,
                               HIST_LEN)
        else:
            K.serial_run_blocks(self._IB, self._FB, self.EV, self.OBS, self._CF, self._icfg,
                                HIST_LEN, _NO_ACTION)
        if self._jittered:
            self._late(np.flatnonzero(self.JOB == K.STEP))
        if self._disturbed:
            self._sense()

    def step_row0(self, action: np.ndarray) -> bool:
        """Step row 0 of a batch of one under ``action`` (a 1-d float array of ``act_dim``
        entries) in one kernel call: the single env's step. False (nothing done) if an entry is
        not finite."""
        if self._drifting:
            if not np.isfinite(action).all():
                return False
            self._drift(np.ones(1, dtype=bool))
        if not K.serial_run_blocks(self._IB, self._FB, self.EV, self.OBS, self._CF, self._icfg,
                                   HIST_LEN, action):
            return False
        if self._jittered:
            self._late(np.zeros(1, dtype=np.int64))
        if self._disturbed:
            self._sense()
        return True

    def _drift(self, rows: np.ndarray) -> None:
        """With ``drift``: set the lamp's nominal intensity and the substrate's stiffness of the
        ``rows`` about to step to their drifted values at the row's time (a linear drift from
        the episode's plant to ``1 + DRIFT`` of it over :data:`DRIFT_TIME`, then held). Rows
        without a drift (a planner's copies) are left alone."""
        rows = rows & (self.DRIFT != 0.0).any(axis=1)
        f = np.minimum(np.maximum(self.T[rows], 0.0) / DRIFT_TIME, 1.0)
        self.PB[rows, K.I_] = self.PLANT[rows, K.I_] * (1.0 + self.DRIFT[rows, 0] * f)
        self.P[rows, K.E_] = self.PLANT[rows, K.E_] * (1.0 + self.DRIFT[rows, 1] * f)

    def _late(self, rows: np.ndarray) -> None:
        """With ``event_jitter``: the decision of each of ``rows`` (just stepped to an event:
        a maximum of ``r`` or an apex) is taken a time ``U(0, event_jitter)`` after the exact
        event, drawn from the row's sensor generator: the rows go on under the same action
        for that time. The step's reward, its apexes and its duration include the delay."""
        jitter = self.config.sensor.event_jitter
        job = self.JOB.copy()
        cf = self._CF.copy()
        icfg = self._icfg.copy()
        icfg[K.I_DECISION] = K.DEC_FIXED
        for k in rows:
            if self.DIAG[k, K.D_STATUS] != K.OK or self.sensor_rngs[k] is None:
                continue  # a failed step; a planner's copy (it decides at the exact event)
            cf[K.C_DT] = self.sensor_rngs[k].uniform(0.0, jitter)
            rew, terms, diag = float(self.REW[k]), self.TERMS[k].copy(), self.DIAG[k].copy()
            self.JOB[:] = K.SKIP
            self.JOB[k] = K.STEP
            K.serial_run_blocks(self._IB, self._FB, self.EV, self.OBS, cf, icfg, HIST_LEN,
                                _NO_ACTION)
            self.CNT[k, K.K_NSTEP] -= 1  # one decision, in two kernel calls
            self.REW[k] += rew
            self.TERMS[k] += terms
            d = self.DIAG[k]
            if d[K.D_NAPEX] == 0:  # no apex in the delay: the step's last apex stays
                d[K.D_APEX], d[K.D_ERR] = diag[K.D_APEX], diag[K.D_ERR]
            d[K.D_NAPEX] += diag[K.D_NAPEX]
            d[K.D_DT] += diag[K.D_DT]
        self.JOB[:] = job

    def _sense(self) -> None:
        """Disturb the observations of the envs just run: Gaussian noise of ``obs_noise``
        observation scales on ``(y, ydot, r, rdot, phi)`` and on every apex height as it is
        recorded (the height sensor that measures ``y`` measures the apexes: each apex is read
        once, and the observation's apex columns show those readings), and ``phi`` read as 0
        (its scaled centre) when not observed. ``NOISE`` and ``HNOISE`` keep the noise in
        physical units, so that a planner reading the state sees what the sensor saw
        (:meth:`sensor_state`, :meth:`sensed_apexes`). The coating flag (a photodiode's switch)
        stays exact."""
        sensor = self.config.sensor
        ran = self.JOB != K.SKIP
        if sensor.obs_noise > 0:
            n_obs = self.config.n_obs_apexes
            c6, s6 = OBS_CENTER[6], OBS_SCALE[6]
            for k in np.flatnonzero(ran & self._noisy):
                rng = self.sensor_rngs[k]
                z = rng.standard_normal(5) * sensor.obs_noise
                self.NOISE[k] = z * OBS_SCALE[:5]
                o = self.OBS[k, :5].astype(np.float64) + z
                self.OBS[k, :5] = np.clip(o, -OBS_CLIP, OBS_CLIP)
                # the apexes recorded since the last reading (a reset starts the count at 0)
                nh = int(self.CNT[k, K.K_NHIST])
                new = min(nh - int(self._nseen[k]), HIST_LEN)
                if new > 0:
                    idx = np.arange(nh - new, nh) % HIST_LEN
                    self.HNOISE[k, idx] = rng.standard_normal(new) * (sensor.obs_noise * s6)
                self._nseen[k] = nh
                m = min(nh, n_obs)
                if m:
                    idx = (nh - 1 - np.arange(m)) % HIST_LEN
                    v = (self.HIST[k, idx] + self.HNOISE[k, idx] - c6) / s6
                    self.OBS[k, 6:6 + m] = np.clip(v, -OBS_CLIP, OBS_CLIP)
        if not sensor.observe_phi:
            self.OBS[ran, 4] = 0.0

    def sensed_apexes(self, rows: Rows = None) -> np.ndarray:
        """The newest recorded apex height of ``rows`` as the sensor read it (float64; the
        truth on an env without ``obs_noise``; NaN before the first apex)."""
        idx = self._index(rows)
        nh = self.CNT[idx, K.K_NHIST]
        j = (nh - 1) % HIST_LEN
        h = self.HIST[idx, j] + self.HNOISE[idx, j]
        return np.where(nh > 0, h, np.nan)

    def sensor_state(self, rows: Sequence[int] | np.ndarray | None = None) -> np.ndarray:
        """The state ``(y, ydot, r, rdot, phi)`` as the sensor reads it (float64): the true
        state plus the observation noise of the last step, ``phi`` NaN when not observed.
        Equal to ``S`` on an undisturbed env."""
        idx = slice(None) if rows is None else np.asarray(rows)
        x = self.S[idx] + self.NOISE[idx]
        if not self.config.sensor.observe_phi:
            x = x.copy()
            x[..., 4] = np.nan
        return x

    def snapshot(self, rows: Sequence[int] | np.ndarray | None = None, *, sensed: bool = False,
                 phi: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Copies of the arrays that define the future of ``rows`` (all by default), the state
        a planner copies into its own core (:meth:`restore`).

        ``sensed=True`` gives a planner's view instead of the truth: the state as the sensor
        reads it (:meth:`sensor_state`, ``phi`` replaced by the caller's estimate ``phi`` when
        it is not observed), the apex history as the sensor read it, and, with ``param_jitter``
        or ``drift``, the nominal parameters in place of the plant's. On an undisturbed env both views are
        equal.
        """
        idx = np.arange(self.n) if rows is None else np.asarray(rows)
        snap = {k: getattr(self, k)[idx].copy() for k in STATE_ARRAYS}
        if sensed:
            snap["S"] = self.sensor_state(idx)
            snap["HIST"] += self.HNOISE[idx]
            if phi is not None:
                snap["S"][:, 4] = phi
            plant = self.config.plant
            if plant.param_jitter > 0 or plant.drift > 0:
                nom = plant.params.as_array()
                snap["P"][:] = nom
                snap["PB"][:] = nom
        return snap

    def restore(self, snap: Mapping[str, np.ndarray], rows: Sequence[int] | np.ndarray | slice,
                src: Sequence[int] | np.ndarray | slice | None = None) -> None:
        """Write rows ``src`` (all) of a :meth:`snapshot` into ``rows`` of this core."""
        s = slice(None) if src is None else src
        for k in STATE_ARRAYS:
            getattr(self, k)[rows] = snap[k][s]

    def set_start(self, k: int, state: np.ndarray, params: np.ndarray, warmup: float,
                  sensor_rng: np.random.Generator | None = None,
                  drift: np.ndarray | None = None) -> None:
        """Stage env ``k`` for a reset (then set ``JOB[k] = RESET`` and :meth:`run`); ``drift``
        the relative drift of ``(I, E)`` the episode reaches (``drift`` option)."""
        self.S[k] = state
        self.PB[k] = params
        self.PLANT[k] = params
        self.DRIFT[k] = 0.0 if drift is None else drift
        self.W[k] = warmup
        self.sensor_rngs[k] = sensor_rng
        self._noisy[k] = sensor_rng is not None and self.config.sensor.obs_noise > 0
        self.NOISE[k] = 0.0
        self.HNOISE[k] = 0.0
        self._nseen[k] = 0

    def reset_failed(self, idx: Sequence[int] | np.ndarray) -> None:
        """Raise a clear error if the warm-up of a freshly reset env failed."""
        for k in idx:
            st = int(self.DIAG[k, K.D_STATUS])
            if st != K.OK:
                raise SimulationError(
                    f"env {k}: the warm-up before the episode failed ({K.STATUS_NAMES[st]}); "
                    f"parameters {dict(zip(PARAM_NAMES, self.PB[k].tolist()))}")

    # ------------------------------------------------------------------ info
    def episode_values(self, k: int) -> tuple[float, int, int]:
        """Running episode metrics of env ``k``: mean apex height (0 before the first apex),
        number of apexes, detected period (0: none)."""
        n = int(self.CNT[k, K.K_NEP])
        mean_h = float(self.ACC[k, K.A_SUM_H]) / n if n else 0.0
        return mean_h, n, int(self.CNT[k, K.K_PERIOD])

    def step_info(self, k: int) -> dict[str, Any]:
        """The ``info`` dict of env ``k`` after a step."""
        # one list of the row's ACC, REW, TERMS and DIAG columns, one of its counters
        v = self._FB[k, K.FB_ACC:K.FB_HIST].tolist()
        names = self.term_names
        napex = v[_D + D_NAPEX]
        info: dict[str, Any] = {
            "t": v[_D + D_T],
            "n_apexes": int(napex),
            "in_contact": bool(v[_D + D_CONTACT]),
            "lit": bool(v[_D + D_LIT]),
            "intensity": v[_D + D_I],
            "painting_radius": v[_D + D_RP],
            names[0]: v[_TR],
            names[1]: v[_TR + 1],
            names[2]: v[_TR + 2],
        }
        if napex > 0:
            info["apex_height"] = v[_D + D_APEX]
            err = v[_D + D_ERR]
            if err == err:
                info["return_error"] = err
        if self.has_success:
            info["is_success"] = v[_D + D_SUCCESS] == 1.0
        c = self._IB[k].tolist()
        n = c[_C_NEP]
        info["episode_mean_apex_height"] = v[A_SUM_H] / n if n else 0.0
        info["episode_n_apexes"] = n
        info["episode_period"] = c[_C_PERIOD]
        status = v[_D + D_STATUS]
        if status != OK:
            info["sim_failed"] = True
            info["sim_status"] = K.STATUS_NAMES[int(status)]
        return info

    def reset_info(self, k: int) -> dict[str, Any]:
        """The ``info`` dict of env ``k`` after a reset."""
        d = self.DIAG[k].tolist()
        return {"t": d[D_T], "in_contact": bool(d[D_CONTACT]), "lit": bool(d[D_LIT]),
                "intensity": d[D_I], "painting_radius": d[D_RP]}

    def apex_history(self, k: int, episode_only: bool = True) -> np.ndarray:
        """The kept apex heights of env ``k``, oldest first (at most the last 96)."""
        n = int(self.CNT[k, K.K_NHIST])
        if episode_only:
            n_keep = min(n, int(self.CNT[k, K.K_NEP]), HIST_LEN)
        else:
            n_keep = min(n, HIST_LEN)
        idx = (np.arange(n - n_keep, n)) % HIST_LEN
        return self.HIST[k, idx].copy()

    def state(self, k: int) -> np.ndarray:
        return self.S[k].copy()

    # ------------------------------------------------------------------ copies and steps
    def clone(self, rows: Rows = None, k: int = 1, *, sensed: bool = False,
              phi: np.ndarray | None = None, parallel: bool | None = None) -> "BalloonBatch":
        """A new batch of ``k`` copies of each of ``rows`` (all by default), row ``j * k + c``
        the ``c``-th copy of ``rows[j]``; ``sensed`` and ``phi`` as in :meth:`snapshot`.

        The copy carries everything that defines the future of the rows (not the sensor, the
        late decisions or the drift: the copies are a model, see the true state of what they
        were given and decide at the exact events, with the parameters they were given).
        """
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or k < 1:
            raise ValueError(f"clone: k must be a positive integer, got {k!r}")
        snap = self.snapshot(self._index(rows), sensed=sensed, phi=phi)
        m = len(snap["S"])
        out = BalloonBatch(m * int(k), self.config, parallel)
        out.restore(snap, slice(None), np.repeat(np.arange(m), int(k)))
        return out

    def step(self, actions: Any, rows: Rows = None) -> np.ndarray:
        """Advance ``rows`` (all by default) by one decision under ``actions`` (one row of
        ``act_dim`` actions in [-1, 1] per stepped row, or one for all; a 1-d array for a
        1-d action); the other rows are left as they are. Returns the status of the stepped
        rows (:data:`OK`, or the code of a numerical failure; see :attr:`ok`).

        The actions are used as given: pass float32 values to reproduce what the env does
        with actions from its float32 action space.
        """
        idx = slice(None) if rows is None else rows
        a = np.asarray(actions, dtype=np.float64)
        if a.ndim <= 1 and self.A.shape[1] == 1:
            a = a.reshape(-1, 1)
        self.JOB[:] = K.SKIP
        self.JOB[idx] = K.STEP
        self.A[idx] = a
        self.run()
        return self.DIAG[idx, K.D_STATUS].astype(np.int64)

    def _index(self, rows: Rows) -> np.ndarray:
        if rows is None:
            return np.arange(self.n)
        return np.arange(self.n)[rows]

    # ------------------------------------------------------------------ state get/set
    def set_state(self, state: Any, rows: Rows = None) -> None:
        """Set the physical state ``(y, ydot, r, rdot, phi)`` of ``rows`` (one per row, or one
        for all); the modes, the time and the apex history stay."""
        idx = slice(None) if rows is None else rows
        self.S[idx] = np.asarray(state, dtype=np.float64)

    def set_section_state(self, x: Any, rows: Rows = None) -> None:
        """Set ``rows`` to the section states ``x = (y, ydot, r, phi)`` (``rdot = 0``)."""
        idx = self._index(rows)
        x = np.broadcast_to(np.asarray(x, dtype=np.float64), (idx.size, len(SECTION_IDX)))
        for j, i in enumerate(idx):
            self.S[i, SECTION_IDX] = x[j]
            self.S[i, 3] = 0.0

    # ------------------------------------------------------------------ readouts
    def states(self, rows: Rows = None) -> np.ndarray:
        """A copy of the physical states ``(y, ydot, r, rdot, phi)`` of ``rows``, (m, 5)."""
        return self.S[slice(None) if rows is None else rows].copy()

    def section_state(self, rows: Rows = None, cols: Sequence[int] | None = None) -> np.ndarray:
        """A copy of ``(y, ydot, r, phi)`` (the columns :data:`SECTION_IDX`, or ``cols``, e.g.
        :func:`section_columns` of ``"apex"``) of ``rows``, (m, 4): the point of the Poincare
        section when the rows stand at a maximum of ``r`` (or at an apex)."""
        c = SECTION_IDX if cols is None else list(cols)
        return self.S[slice(None) if rows is None else rows][:, c].copy()

    @property
    def y(self) -> np.ndarray:
        """Height of the centre of every row (a copy)."""
        return self.S[:, 0].copy()

    @property
    def ydot(self) -> np.ndarray:
        """Vertical velocity of every row."""
        return self.S[:, 1].copy()

    @property
    def r(self) -> np.ndarray:
        """Radius of every row."""
        return self.S[:, 2].copy()

    @property
    def rdot(self) -> np.ndarray:
        """Radial velocity of every row."""
        return self.S[:, 3].copy()

    @property
    def phi(self) -> np.ndarray:
        """Cis fraction of every row (the truth, also when the env does not observe it)."""
        return self.S[:, 4].copy()

    @property
    def t(self) -> np.ndarray:
        """Simulated time of every row since the start of its episode."""
        return self.T.copy()

    @property
    def status(self) -> np.ndarray:
        """The status code of every row's last job (:data:`OK` or a failure, :data:`STATUS_NAMES`)."""
        return self.DIAG[:, K.D_STATUS].astype(np.int64)

    @property
    def ok(self) -> np.ndarray:
        """Whether every row's last job ran without a numerical failure (a bool mask)."""
        return self.DIAG[:, K.D_STATUS] == K.OK

    @property
    def reward(self) -> np.ndarray:
        """The reward of every row's last step (a copy)."""
        return self.REW.copy()

    @property
    def nominal_params(self) -> np.ndarray:
        """The nominal parameter array of every row's episode, (n, 11) (a copy)."""
        return self.PB.copy()

    def apex_count(self, rows: Rows = None) -> np.ndarray:
        """Apexes recorded by ``rows`` so far, warm-up included (the index of the next one)."""
        return self.CNT[slice(None) if rows is None else rows, K.K_NHIST].copy()

    def recent_apexes(self, q: int, rows: Rows = None) -> np.ndarray:
        """The last ``q`` (at most :data:`HIST_LEN`) apex heights of ``rows``, oldest first,
        (m, q); where fewer than ``q`` were recorded (:meth:`apex_count`) the first entries
        are not apexes of the row."""
        if not 1 <= q <= HIST_LEN:
            raise ValueError(f"recent_apexes: q must lie in [1, {HIST_LEN}], got {q!r}")
        idx = slice(None) if rows is None else rows
        nh = self.CNT[idx, K.K_NHIST]
        col = (nh[:, None] - q + np.arange(q)[None, :]) % HIST_LEN
        return np.take_along_axis(self.HIST[idx], col, axis=1)

    def episode_metrics(self, k: int) -> dict[str, Any]:
        """Metrics of row ``k``'s episode so far: mean apex height, apexes, detected period,
        the 0-1 test K and the summed reward (see ``LCEBalloonJumpEnv.episode_metrics``)."""
        mean_h, n, _ = self.episode_values(k)
        h = self.apex_history(k)
        period = detect_period(h, max_period=PERIOD_MAX, rtol=0.0,
                               atol=self.config.period_tol) if h.size else None
        K01 = math.nan
        if h.size >= 50:
            try:
                K01 = float(zero_one_test(h))
            except Exception:  # noqa: BLE001 - an analysis failure must not break an episode
                K01 = math.nan
        return {"mean_apex_height": mean_h, "n_apexes": n, "period": period or 0, "K": K01,
                "sum_reward": float(self.ACC[k, K.A_SUM_REWARD])}
