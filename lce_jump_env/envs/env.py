"""``LCEBalloonJumpEnv``: the Gymnasium environment of the self-jumping LCE balloon.

The env is thin: :meth:`EnvSettings.from_kwargs` validates the constructor kwargs once into
records by concern (``env.settings.task``, ``.actuator``, ``.decision``, ``.start``,
``.sensor``, ``.plant``, ``.solver``), and :class:`~lce_jump_env.plant.BalloonBatch` (the public
plant model, :mod:`lce_jump_env.plant`), configured by its own record
(``env.settings.plant_config``), holds the state of a batch of envs and runs the kernel
(:mod:`lce_jump_env.physics`). The single env is a batch of one; the vector envs of
:mod:`lce_jump_env.envs.vector` are the same batch with more rows, so one env gives identical
results alone or in a batch. The settings and constants are in :mod:`.core`.
"""

from __future__ import annotations

from typing import Any, Mapping

import gymnasium as gym
import numpy as np

from .. import physics as K
from ..params import BalloonParams, as_real_array
from ..plant import (OBS_CENTER, OBS_CLIP, OBS_NAMES, OBS_SCALE, STATE_ARRAYS,  # noqa: F401
                     BalloonBatch)
from .core import (CONTROLS, DECISIONS, STEP,
                   EnvSettings)
from .orbit import apply_dense, orbit_observation

__all__ = ["LCEBalloonJumpEnv", "EnvSettings", "BalloonBatch", "CONTROLS", "DECISIONS",
           "STATE_ARRAYS", "OBS_CENTER", "OBS_SCALE", "OBS_CLIP", "OBS_NAMES"]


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

    Out-of-range actions are clipped to [-1, 1]; a NaN or infinite action raises ``ValueError``,
    a boolean a ``TypeError``.
    The action is held for ``control_dt`` (``decision="fixed"``), until the next maximum of
    ``r``, one beating cycle, one Poincare return (``decision="cycle"``), or until the next
    apex of a jump (``decision="apex"``: ``ydot = 0`` in flight, one return of the apex map).
    With ``cycle`` and ``apex`` a decision lasts at most ``max_cycle_time`` and the episode
    starts on the section (the first maximum of ``r``, or the first apex, after the warm-up),
    so every observation lies on it.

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

    With ``obs_mode="orbit"`` (``decision="cycle"`` or ``"apex"``) the observation is instead
    ``Box(-10, 10, (5,), float32)``, the h = 2.505 period-1 orbit's own coordinates computed from
    the observation above (so from what the sensor read): the section state's deviation from
    the orbit's fixed point in the section's deviation scales, magnified 100 times (clipped to
    +-10), and the section LQR's action ``-K (x - x*)`` (:mod:`lce_jump_env.envs.orbit`);
    ``obs_mode="orbit_state"``: these five followed by the observation above.

    ## Rewards

    Set by ``task`` (see :mod:`lce_jump_env.envs.tasks`, where each formula is documented); always
    three named terms, all in ``info``: ``reward_<main>`` summed over the apexes of the step,
    ``reward_ctrl = -w_ctrl mean(a^2) dt`` and ``reward_light = -w_light I tau_lit``.

    - ``"periodic"`` (default): ``exp(-|h_n - h_(n-k)| / sigma)`` per return; period ``k = 1``;
    - ``"chaotic"``: ``min(1, min_j |h_n - h_(n-j)| / sigma)`` per return;
    - ``"height"``: ``h_n`` per return, with the light cost ``w_light = 1``;
    - ``"target_height"``: ``exp(-|h_n - target| / sigma)`` per return.

    ``info["is_success"]`` (not for ``height``): the last ``window`` returns of the episode all
    met the task's tolerance.

    ``task_kwargs={"dense": rho_d}`` (periodic, period 1, ``decision="cycle"`` or ``"apex"``;
    off by default): ``reward_periodic`` of a step is ``w_main * exp(-q / rho_d)`` instead,
    ``q`` the section LQR's scaled cost-to-go of the state the step ends on (``q = 1`` where
    the LQR's action reaches the band's edge); ``is_success`` is unchanged.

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

    The keywords are flat; ``env.settings`` keeps each in one field of a record by concern
    (``lce_jump_env.envs.core.OPTIONS``): ``settings.task``, ``settings.actuator``
    (``control``, the bands, ``action_levels``), ``settings.decision`` (``decision`` as
    ``mode``, ``control_dt``, ``max_cycle_time``, ``n_obs_apexes``), ``settings.start``
    (``init_noise``, ``warmup``, ``start_state`` as ``state``, ``start_noise`` as ``noise``),
    ``settings.sensor`` (``obs_noise``, ``observe_phi``, ``event_jitter``),
    ``settings.plant`` (``params``, ``param_ranges``, ``param_jitter``, ``drift``) and
    ``settings.solver`` (``rtol``, ``atol``).

    - ``task`` (``"periodic"``): ``"periodic"``, ``"chaotic"``, ``"height"``, ``"target_height"``
      or a :class:`~lce_jump_env.envs.tasks.Task`; ``task_kwargs`` its fields (``period``, ``sigma``,
      ``tol``, ``window``, ``w_main``, ``w_ctrl``, ``w_light``, ``lags``, ``target``, ``dense``).
    - ``control`` (``"intensity"``), ``intensity_band`` (0.05), ``radius_band`` (0.05).
    - ``decision`` (``"fixed"``), ``control_dt`` (0.5), ``max_cycle_time`` (20).
    - ``obs_mode`` (``"state"``): ``"orbit"`` for the period-1 orbit's coordinates (above);
      with ``task_kwargs={"dense": ...}`` it needs the nominal plant (no ``params``,
      ``param_ranges`` or :meth:`set_params`), the intensity as the actuator and its band 0.05
      (a ``ValueError`` otherwise).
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
    - Robustness (all off by default; with their defaults every result is unchanged, bit for
      bit; the same in the vector env and the SB3 adapter, reproducible by seed):
      ``obs_noise`` (0, at most 1) adds Gaussian noise of that many observation scales to every
      channel a sensor measures: ``(y, ydot, r, rdot, phi)`` of every observation (1e-3: a
      thousandth of the scale ``s`` of the table above) and every apex height, read once as it
      is recorded (the apex columns show those readings); ``observe_phi`` (True): when False,
      ``phi`` reads 0 (a real balloon shows its height and radius, not its chemistry);
      ``event_jitter`` (0, at most 0.5, ``cycle``/``apex`` decisions only): each decision is
      taken ``U(0, event_jitter)`` time units after its exact event, the step's action held
      through the delay; ``param_jitter`` (0): at every reset each parameter of the plant is
      drawn within ``+- param_jitter`` (relative) of its nominal value, while controllers keep
      the nominal model, and only a plant that beats under its nominal light is kept (drawn
      again otherwise, start included, from ``np_random``; the reset ``info["plant_draws"]``
      counts the draws); ``drift`` (0): the lamp's nominal intensity and the substrate's
      stiffness ``E`` drift linearly to ``1 + drift * U(-1, 1)`` of the episode's plant over 400
      time units, then hold. The sensor has its own generator, drawn from ``np_random`` at
      reset.

      Exact by design: the coating flag (a photodiode's switch: open or not), the instants of
      the ``cycle``/``apex`` decisions (an event trigger; late with ``event_jitter``) and the
      clock ``t``. The rest of ``info`` is ground truth (the true apex height, the reward
      terms, ``is_success``, the metrics): a policy in the benchmark is handed only ``t``,
      ``n_apexes``, ``lit`` and the sensed ``apex_height``
      (:func:`lce_jump_env.control.controllers.policy_info`).
    - Bounds (a ``ValueError`` names the option and its range): ``control_dt`` in [1e-3, 1e3],
      ``max_cycle_time`` in (0, 1e3], ``warmup`` in [0, 1e4], ``rtol``/``atol`` in
      [1e-14, 1e-3], ``init_noise`` and ``start_noise`` in [0, 0.1] (a ``start_noise`` draw
      that leaves the physical states is drawn again), ``action_levels`` 0 or in [2, 1001];
      ``reset(options={"params": ...})`` is checked as :meth:`set_params` checks.
    - ``render_mode``: ``"rgb_array"`` (``"human"`` through ``HumanRendering``, applied by
      ``gymnasium.make``); ``render_width``, ``render_height`` (256).

    ## Version History

    - v0: initial release. 0.2.0: ``obs_noise`` noises the apex heights too (observations
      under ``obs_noise`` differ from 0.1's); ``param_jitter`` keeps only plants that beat;
      ``event_jitter`` and ``drift`` added; the defaults unchanged. ``obs_mode="orbit"`` and
      the periodic task's ``dense`` added (off by default; the defaults unchanged).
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
        self._act_shape = (self.settings.actuator.act_dim,)
        self._core = BalloonBatch(1, self.settings.plant_config)
        self._A0 = self._core.A[0]  # views of the one row
        self._OBS0 = self._core.OBS[0]
        self._nominal = self.settings.plant.params
        self._has_reset = False
        #: the orbit model of obs_mode="orbit" (None: the state observation)
        self._orbit_obs = self.settings.orbit if self.settings.decision.obs_mode != "state" \
            else None
        self._with_state = self.settings.decision.obs_mode == "orbit_state"
        self._dense = self.settings.dense > 0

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
        ep = self.settings.draw_episode(self.np_random, options, self._nominal)
        core.set_start(0, ep.state, ep.params, ep.warmup, ep.sensor_rng, ep.drift)
        core.JOB[0] = K.RESET
        core.run()
        core.reset_failed([0])
        self._has_reset = True
        info = core.reset_info(0)
        if self.settings.plant.param_jitter > 0:
            info["plant_draws"] = ep.draws
        return self._obs(), info

    def _obs(self) -> np.ndarray:
        """The agent's observation of the row (a fresh array): the env's, or the orbit's."""
        if self._orbit_obs is None:
            return self._OBS0.copy()
        return orbit_observation(self._core.OBS[:1], self._orbit_obs, self._with_state)[0]

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if not self._has_reset:
            raise RuntimeError("call reset() before step()")
        core = self._core
        if (type(action) is np.ndarray and action.shape == self._act_shape
                and action.dtype.char in "fd" and not self.settings.actuator.action_levels):
            # the common case (an array from the action space): checked, copied and stepped
            # in one kernel call
            if not core.step_row0(action):
                raise ValueError(f"action must be finite, got {action.tolist()}")
        else:
            a = as_real_array(action, "action", allow_bool=False)
            if a.shape != self._act_shape:
                if a.size != self._act_shape[0]:
                    raise ValueError(f"action must have shape {self._act_shape}, got {a.shape}")
                a = a.reshape(self._act_shape)
            if not np.isfinite(a).all():
                raise ValueError(f"action must be finite, got {a.tolist()}")
            self._A0[:] = self.settings.actuator.action_values(a)
            core.JOB[0] = STEP
            core.run()
        if self._dense:
            apply_dense(self.settings, core)
        info = core.step_info(0)
        terminated = "sim_failed" in info
        if terminated:
            self._has_reset = False
        return self._obs(), core.REW.item(0), terminated, False, info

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
        act = self.settings.actuator
        b = act.intensity_band if act.control != "painting_radius" else 0.0
        return (max(0.0, I0 - b), I0 + b)

    def set_params(self, params: BalloonParams | Mapping[str, float]) -> None:
        """Set the nominal parameters used from the next reset on (for ``env_method``).

        A mapping replaces the given fields of the current nominal set. The set must keep the
        controls physical over the action band (as for the vector envs): a ``ValueError``
        otherwise, and the nominal set stays as it was.
        """
        p = params if isinstance(params, BalloonParams) else self._nominal.replace(**dict(params))
        if self.settings.orbit is not None and p != self.settings.plant.params:
            raise ValueError("obs_mode='orbit' and the dense reward use the orbit of the nominal "
                             "plant: its parameters cannot be set")
        self._nominal = self.settings.actuator.check_nominal(p)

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
