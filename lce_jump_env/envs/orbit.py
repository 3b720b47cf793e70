"""The period-1 orbit's own coordinates: the env options ``obs_mode="orbit"`` and the periodic
task's ``dense`` reward.

On the section of a one-decision-per-beat (``decision="cycle"``, at a maximum of ``r``) or
per-apex env (``decision="apex"``), the h = 2.505 period-1 orbit is a fixed point ``x*`` of the
section map, with the LQR of that map (gain ``K``, cost-to-go matrix ``P`` for ``Q = I``,
``R = 1e-4``) and ``rho``, the ``d P d`` at which the LQR's action ``|K d|`` first reaches the
band's edge (:func:`lce_jump_env.control.lookahead.lqr_cost`). :data:`ORBITS` holds them as
numbers: the envs layer does not import the controllers, and the numbers cost nothing at run
time. ``tests/test_orbit_env.py`` checks that they are what ``lqr_cost`` computes now (their
generator)::

    from lce_jump_env.control.lookahead import lqr_cost
    lqr_cost("LCEBalloonJumpCycle-v0"); lqr_cost("LCEBalloonJumpApex-v0")

- ``obs_mode="orbit"``: the observation is ``(z, u)``, ``z = clip((x - x*) / (w * ORBIT_SCALE),
  -10, 10)`` the deviation of the sensed section state ``x`` from the orbit in the section's
  deviation scales ``w`` (``(1, 1, 0.3, 0.15)`` of ``(y, ydot, r, phi)`` at a maximum of ``r``,
  ``(1, 0.3, 0.3, 0.15)`` of ``(y, r, rdot, phi)`` at an apex), magnified by ``1 / ORBIT_SCALE``
  (a deviation of 1e-2 reads 1), and ``u = clip(-K (x - x*), -10, 10)``, the section LQR's
  action (its projection on the orbit's unstable direction, in units of the band). ``x`` is
  read from the env's own (sensed) observation only: with ``obs_noise`` it is noised, without
  ``phi`` (``observe_phi=False``) its ``phi`` is the value the observation shows.
  ``obs_mode="orbit_state"``: ``(z, u)`` followed by the env's state observation (for starts
  far from the orbit, where ``z`` is clipped).
- ``task_kwargs={"dense": rho_d}`` (the periodic task, period 1): the main reward term of a step
  is ``w_main * exp(-q / rho_d)`` instead of the returns' terms, ``q = d P d / rho`` the scaled
  cost-to-go of the state ``d = x - x*`` the step ends on (the true state, as every reward
  term is: ``q = 1`` where the LQR's action reaches the band's edge); ``reward_ctrl`` and
  ``reward_light`` are unchanged and ``is_success`` is the task's.

Both are defined for the plant the numbers were computed for: the nominal parameters
(``I = 0.51``), the light's intensity as the actuator with its band 0.05; other settings are a
``ValueError`` that says so (:func:`check_orbit_settings`).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from ..params import BalloonParams
from ..physics import A_SUM_REWARD
from ..plant import OBS_CENTER, OBS_SCALE, SECTION_COLUMNS

__all__ = ["OrbitModel", "ORBITS", "OBS_MODES", "ORBIT_SCALE", "ORBIT_CLIP", "ORBIT_OBS_DIM",
           "orbit_observation", "orbit_cost", "check_orbit_settings", "agent_observation",
           "apply_dense"]

#: the observation modes: the env's state observation, or the orbit's coordinates
OBS_MODES = ("state", "orbit", "orbit_state")
#: the deviation (in the section's deviation scales) that reads 1 in the orbit observation
ORBIT_SCALE = 1e-2
#: the orbit observation's bound
ORBIT_CLIP = 10.0
#: the orbit observation's length: four deviations and the LQR's action
ORBIT_OBS_DIM = 5
#: the deviation scales of ``(y, ydot, r, rdot, phi)`` (those of
#: :data:`lce_jump_env.control.section.DEVIATION_WEIGHTS`)
_WEIGHTS = np.array([1.0, 1.0, 0.3, 0.3, 0.15])


class OrbitModel(NamedTuple):
    """The section LQR of the h = 2.505 orbit on one section: the state columns of the section
    state, its fixed point ``x_star``, the LQR gain ``K``, the cost-to-go matrix ``P`` and
    ``rho`` (``q = d P d / rho``)."""

    cols: tuple[int, ...]
    x_star: np.ndarray
    K: np.ndarray
    P: np.ndarray
    rho: float

    @property
    def weights(self) -> np.ndarray:
        """The deviation scales of the section state's columns."""
        return _WEIGHTS[list(self.cols)]


#: decision mode -> the orbit's section LQR (``lqr_cost`` of ``LCEBalloonJumpCycle-v0`` and of
#: ``LCEBalloonJumpApex-v0``; Newton residuals 2.3e-14 and 2.8e-14)
ORBITS: dict[str, OrbitModel] = {
    "cycle": OrbitModel(
        cols=SECTION_COLUMNS["cycle"][0],
        x_star=np.array([1.4134855461025766, 1.3583321852127512, 1.4055399862417743,
                         0.2304215431685682]),
        K=np.array([56.06031883632968, 262.5078708763138, -54.226036609283476,
                    42.17467305239681]),
        P=np.array([[3.256778948397483, 9.71131099643224, -3.317731494857528, 1.2170470775138365],
                    [9.711310996432237, 45.689247556405896, -14.04384811585869, 6.130850561347665],
                    [-3.317731494857525, -14.043848115858685, 7.253105921254064,
                     -1.4705481867580694],
                    [1.217047077513838, 6.130850561347674, -1.4705481867580716,
                     1.9767157299963438]]),
        rho=0.0005662263347098236),
    "apex": OrbitModel(
        cols=SECTION_COLUMNS["apex"][0],
        x_star=np.array([2.505278026022597, 0.7783173731037771, -0.07999850032091438,
                         0.11643253846579443]),
        K=np.array([90.04913719940714, 0.23642917348422562, 200.80225239681457,
                    -29.28161120044148]),
        P=np.array([[5.246821682516829, 1.2381904370070815, 10.64626959790834, -1.4324251706791675],
                    [1.2381904370070758, 5.434608156729718, 2.1164161274285616, 0.5967949967625419],
                    [10.646269597908319, 2.116416127428579, 28.166775951292095, -3.889832242015059],
                    [-1.432425170679165, 0.5967949967625394, -3.8898322420150593,
                     1.7476520003962202]]),
        rho=0.0005971044913781914),
}


def orbit_observation(obs: np.ndarray, model: OrbitModel, with_state: bool = False
                      ) -> np.ndarray:
    """The orbit observations ``(n, 5)`` float32 of the env's observations ``obs`` ``(n, d)``
    (their state columns, unscaled): ``(z, u)`` of the module's docstring; ``with_state``:
    followed by ``obs`` itself (``(n, 5 + d)``, ``obs_mode="orbit_state"``)."""
    o = np.asarray(obs, dtype=np.float32)
    cols = list(model.cols)
    x = o[:, cols].astype(np.float64) * OBS_SCALE[cols] + OBS_CENTER[cols]
    d = x - model.x_star
    out = np.empty((len(o), ORBIT_OBS_DIM), dtype=np.float64)
    out[:, :4] = d / (model.weights * ORBIT_SCALE)
    out[:, 4] = -(d @ model.K)
    np.clip(out, -ORBIT_CLIP, ORBIT_CLIP, out=out)
    out[~np.isfinite(out)] = 0.0  # not reached: the observation is finite (clipped)
    if with_state:
        return np.concatenate([out.astype(np.float32), o], axis=1)
    return out.astype(np.float32)


def orbit_cost(states: np.ndarray, model: OrbitModel) -> np.ndarray:
    """The scaled cost-to-go ``q = d P d / rho`` ``(n,)`` of states ``(n, 5)`` (``inf`` for a
    non-finite state)."""
    d = np.asarray(states, dtype=np.float64)[:, list(model.cols)] - model.x_star
    q = np.einsum("ni,ij,nj->n", d, model.P, d) / model.rho
    return np.where(np.isfinite(q), q, np.inf)


def check_orbit_settings(what: str, decision: str, control: str, intensity_band: float,
                         params: BalloonParams, param_ranges: dict[str, Any],
                         nominal: BalloonParams) -> OrbitModel:
    """The orbit model of ``decision`` if the settings are those it was computed for; a
    ``ValueError`` naming ``what`` (the option) and the setting otherwise."""
    if decision not in ORBITS:
        raise ValueError(f"{what} is defined on the section of decision='cycle' or 'apex' (the "
                         f"orbit's fixed point), not decision={decision!r}")
    if control != "intensity" or intensity_band != 0.05:
        raise ValueError(f"{what} uses the section LQR of the light's intensity with the band "
                         f"0.05; got control={control!r}, intensity_band={intensity_band:g}")
    if params != nominal or param_ranges:
        raise ValueError(f"{what} uses the orbit of the nominal plant (I = {nominal.I:g}); it "
                         f"cannot be combined with other params or param_ranges (param_jitter "
                         f"and drift are fine: the controller's model stays nominal)")
    return ORBITS[decision]


def agent_observation(settings: Any, obs: np.ndarray) -> np.ndarray:
    """What the agent is shown of the env's observations ``obs`` ``(n, d)`` (a fresh array):
    ``obs`` itself, or with ``obs_mode="orbit"`` their orbit observations (``"orbit_state"``:
    followed by ``obs``)."""
    mode = settings.decision.obs_mode
    if mode != "state":
        return orbit_observation(obs, settings.orbit, mode == "orbit_state")
    return obs.copy()


def apply_dense(settings: Any, core: Any, rows: Any = None) -> None:
    """With the periodic task's ``dense``, the main reward term of the stepped ``rows`` of the
    plant ``core`` (a :class:`~lce_jump_env.plant.BalloonBatch`; None: all) becomes
    ``w_main * exp(-q / dense)`` of the state each ends on, in its reward and its ``info``; a
    no-op without ``dense``."""
    rho = settings.dense
    if not rho:
        return
    idx = np.arange(core.n) if rows is None else np.asarray(rows)
    if idx.dtype == bool:
        idx = np.flatnonzero(idx)
    if not idx.size:
        return
    q = orbit_cost(core.S[idx], settings.orbit)
    term = settings.task.w_main * np.exp(-q / rho)
    change = term - core.TERMS[idx, 0]
    core.REW[idx] += change
    core.ACC[idx, A_SUM_REWARD] += change  # the episode's sum of rewards (episode_metrics)
    core.TERMS[idx, 0] = term
