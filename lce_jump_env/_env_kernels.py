"""The env's step kernel: one fused numba call advances every env of a batch by one decision.

Per env it applies the action to the parameters, integrates with
:func:`lce_jump_env.physics.event_integrate` to the end of the decision (a fixed ``control_dt``
or the next maximum of ``r``), turns the events of the step into the task's reward terms, keeps
the apex history and the running episode metrics, and writes the float32 observation.
:func:`batch_run` spreads the envs over the cores (``prange``); :func:`serial_run` is the same
loop on one core for the single env. Both call :func:`_run_one`, so an env gives bit-identical
results alone or in a batch.

Kernels are pure: arrays in, arrays and status codes out; the random draws of a reset (initial
state, parameters) are made by the Python layer and passed in.

``cache=False`` on purpose: these kernels call the cached kernels of ``physics``, and numba's
cache does not notice edits to a cached function imported from another module. The one-off
compile costs a few seconds per process. (Meant to move into ``physics.py`` later.)
"""

from __future__ import annotations

import math
import os

import numba as nb
import numpy as np
from numba import prange

from . import physics as ph

# Threading layer. With numba's default choice here (OpenMP, GNU libgomp) a parallel batch on
# this 2-core machine ran 5-10x *slower* than one core while other jobs were running: the
# spin-waiting OpenMP worker competes with the threads that do the work. numba's own "workqueue" layer scales (2x on 2 cores). Pick
# it unless the user chose a layer (NUMBA_THREADING_LAYER); it takes effect only if no parallel
# kernel has run yet in this process. OMP_WAIT_POLICY=passive also cures the OpenMP layer.
if "NUMBA_THREADING_LAYER" not in os.environ and nb.config.THREADING_LAYER == "default":
    nb.config.THREADING_LAYER = "workqueue"

# No fastmath (bit-for-bit determinism of chaotic trajectories); error_model="numpy" as in
# physics: a division by zero gives inf/nan, which the status checks catch.
jit = nb.njit(cache=False, error_model="numpy")
pjit = nb.njit(cache=False, error_model="numpy", parallel=True)

# JOB codes, one per env and call
SKIP = 0
STEP = 1
RESET = 2

# control modes
CTRL_INTENSITY = 0
CTRL_RADIUS = 1
CTRL_BOTH = 2

# decision modes
DEC_FIXED = 0
DEC_CYCLE = 1

# float config cfg[]
C_DT, C_MAX_CYCLE, C_MIN_CYCLE, C_RTOL, C_ATOL, C_HMAX, C_I_BAND, C_RP_BAND, C_OBS_CLIP, \
    C_PERIOD_ATOL = range(10)
N_CFG = 10
# int config icfg[]
I_CONTROL, I_DECISION, I_MAX_STEPS, I_N_OBS_APEX, I_PERIOD_MAX = range(5)
N_ICFG = 5

# task vector (see tasks.py)
TASK_ID, T_LAG, T_SIGMA, T_TOL, T_W_MAIN, T_W_CTRL, T_W_LIGHT, T_TARGET, T_WINDOW = range(9)
TASK_HEIGHT, TASK_PERIODIC, TASK_CHAOTIC, TASK_TARGET = range(4)

# integer per-env counters CNT[k]
K_NHIST, K_NEP, K_STREAK, K_PERIOD, K_NSTEP = range(5)
N_CNT = 5
# float per-env accumulators ACC[k]
A_SUM_H, A_SUM_REWARD = range(2)
N_ACC = 2

# per-step diagnostics DIAG[k]
D_APEX, D_NAPEX, D_CONTACT, D_LIT, D_STATUS, D_SUCCESS, D_ERR, D_I, D_RP, D_DT, D_T = range(11)
N_DIAG = 11

# reward terms TERMS[k]: main, ctrl, light
N_TERMS = 3

N_OBS_STATE = 6  # y, ydot, r, rdot, phi, lit
# obs_center / obs_scale hold 7 entries: the 5 state components, lit, apex height

_RECORD = (1 << ph.APEX) | (1 << ph.LIGHT_ON) | (1 << ph.LIGHT_OFF)

#: status of a kernel call that ran without a problem (DONE or STOPPED of the integrator)
OK = 0


@jit
def _clip1(a):
    if a > 1.0:
        return 1.0
    if a < -1.0:
        return -1.0
    return a


@jit
def _set_lit(s, p, mode):
    """Recompute the light flag after R_p changed (the tie rule of physics.initial_mode)."""
    R_p = p[ph.R_P_]
    if abs(s[2] - R_p) <= 1e-12 * max(1.0, R_p):
        mode[0] = 1 if s[3] > 0.0 else 0
    else:
        mode[0] = 1 if s[2] > R_p else 0


@jit
def _apply_action(a, pb, p, s, mode, icfg, cfg):
    """Map the clipped action onto the parameters; returns ``sum(a**2)/dim``."""
    control = icfg[I_CONTROL]
    j = 0
    sq = 0.0
    n = 0
    if control == CTRL_INTENSITY or control == CTRL_BOTH:
        u = _clip1(a[0])
        p[ph.I_] = max(0.0, pb[ph.I_] + cfg[C_I_BAND] * u)
        sq += u * u
        n += 1
        j = 1
    if control == CTRL_RADIUS or control == CTRL_BOTH:
        u = _clip1(a[j])
        rp = pb[ph.R_P_] + cfg[C_RP_BAND] * u
        sq += u * u
        n += 1
        if rp != p[ph.R_P_]:
            p[ph.R_P_] = rp
            _set_lit(s, p, mode)
    return sq / n


@jit
def _detect_period(hist, n, kmax, atol):
    """Smallest period k <= kmax of the newest returns (analysis.detect_period's rule), or 0."""
    L = hist.shape[0]
    n_av = min(n, L)
    for k in range(1, kmax + 1):
        m = min(max(4 * k, 16), n_av - k)
        if m < max(2 * k, 4):
            break
        ok = True
        for i in range(m):
            a = hist[(n - 1 - i) % L]
            b = hist[(n - 1 - i - k) % L]
            if not abs(a - b) <= atol:
                ok = False
                break
        if ok:
            return k
    return 0


@jit
def _return_reward(task, hist, n):
    """Reward, error and success flag of the newest return hist[(n-1) % L] (see tasks.py)."""
    L = hist.shape[0]
    hn = hist[(n - 1) % L]
    tid = int(task[TASK_ID])
    w = task[T_W_MAIN]
    if tid == TASK_HEIGHT:
        return w * hn, math.nan, False
    if tid == TASK_PERIODIC:
        k = int(task[T_LAG])
        if n <= k or k >= L:
            return 0.0, math.nan, False
        e = abs(hn - hist[(n - 1 - k) % L])
        return w * math.exp(-e / task[T_SIGMA]), e, e < task[T_TOL]
    if tid == TASK_CHAOTIC:
        if n < 2:
            return 0.0, math.nan, False
        jmax = min(int(task[T_LAG]), n - 1, L - 1)
        d = math.inf
        for j in range(1, jmax + 1):
            d = min(d, abs(hn - hist[(n - 1 - j) % L]))
        return w * min(1.0, d / task[T_SIGMA]), d, d > task[T_TOL]
    # TASK_TARGET
    e = abs(hn - task[T_TARGET])
    return w * math.exp(-e / task[T_SIGMA]), e, e < task[T_TOL]


@jit
def _advance(k, S, M, T, H, P, EV, HIST, CNT, ACC, t_end, stop_kind, episode, task, cfg, icfg,
             out):
    """Integrate env k to ``t_end`` (or the stop event); digest apexes and light switches.

    ``out`` (float64[6]) receives: main reward, number of apexes, last apex height, last return
    error, time lit, last return's success flag. Returns the integrator status mapped to OK.
    """
    s = S[k]
    mode = M[k]
    p = P[k]
    ev = EV[k]
    hist = HIST[k]
    L = hist.shape[0]
    no_out = np.empty((0, ph.N_OUT_COLS))
    t_start = T[k]
    lit = mode[0] != 0
    t_mark = t_start
    tau_lit = 0.0
    main = 0.0
    n_apex = 0
    last_h = math.nan
    last_e = math.nan
    last_ok = math.nan
    kmax = icfg[I_PERIOD_MAX]
    status = OK
    while True:
        res = ph.event_integrate(s, mode, T[k], t_end, p, cfg[C_RTOL], cfg[C_ATOL], H[k],
                                 cfg[C_HMAX], 0.0, 0.0, 0, no_out, ev, T[k], _RECORD,
                                 icfg[I_MAX_STEPS], stop_kind)
        st = res[0]
        T[k] = res[1]
        n_ev = res[5]
        H[k] = res[6]
        for i in range(n_ev):
            kind = int(ev[i, 0])
            te = ev[i, 1]
            if kind == ph.APEX:
                h = ev[i, 2]
                n = CNT[k, K_NHIST] + 1
                CNT[k, K_NHIST] = n
                hist[(n - 1) % L] = h
                CNT[k, K_PERIOD] = _detect_period(hist, n, kmax, cfg[C_PERIOD_ATOL])
                if episode:
                    r, e, good = _return_reward(task, hist, n)
                    main += r
                    n_apex += 1
                    last_h = h
                    last_e = e
                    CNT[k, K_NEP] += 1
                    ACC[k, A_SUM_H] += h
                    CNT[k, K_STREAK] = CNT[k, K_STREAK] + 1 if good else 0
                    last_ok = 1.0 if good else 0.0
            elif kind == ph.LIGHT_ON:
                lit = True
                t_mark = te
            elif kind == ph.LIGHT_OFF:
                if lit:
                    tau_lit += te - t_mark
                lit = False
        if st == ph.EV_FULL:
            continue
        if st == ph.STOPPED:
            if T[k] - t_start < cfg[C_MIN_CYCLE]:
                continue  # the maximum of r the last decision stopped at: go on to the next
            break
        if st != ph.DONE:
            status = st
        break
    if lit:
        tau_lit += T[k] - t_mark
    out[0] = main
    out[1] = n_apex
    out[2] = last_h
    out[3] = last_e
    out[4] = tau_lit
    out[5] = last_ok
    return status


@jit
def _finite5(s):
    for i in range(5):
        if not math.isfinite(s[i]):
            return False
    return s[2] > 0.0


@jit
def _write_obs(k, S, M, HIST, CNT, OBS, obs_c, obs_s, icfg, cfg):
    clip = cfg[C_OBS_CLIP]
    s = S[k]
    for i in range(5):
        v = (s[i] - obs_c[i]) / obs_s[i]
        OBS[k, i] = min(clip, max(-clip, v))
    OBS[k, 5] = (M[k, 0] - obs_c[5]) / obs_s[5]
    hist = HIST[k]
    L = hist.shape[0]
    n = CNT[k, K_NHIST]
    for j in range(icfg[I_N_OBS_APEX]):
        if j < n and j < L:
            v = (hist[(n - 1 - j) % L] - obs_c[6]) / obs_s[6]
            OBS[k, N_OBS_STATE + j] = min(clip, max(-clip, v))
        else:
            OBS[k, N_OBS_STATE + j] = 0.0


@jit
def _run_one(k, JOB, A, S, M, T, H, P, PB, W, HIST, CNT, ACC, EV, OBS, REW, TERMS, DIAG, cfg,
             icfg, task, obs_c, obs_s):
    job = JOB[k]
    if job == SKIP:
        return
    out = np.empty(6)
    s_prev = np.empty(5)
    for i in range(5):
        s_prev[i] = S[k, i]
    m_prev0 = M[k, 0]
    m_prev1 = M[k, 1]
    status = OK
    d = DIAG[k]
    if job == RESET:
        for i in range(11):
            P[k, i] = PB[k, i]
        ph.initial_mode(S[k], P[k], M[k])
        for i in range(CNT.shape[1]):
            CNT[k, i] = 0
        for i in range(ACC.shape[1]):
            ACC[k, i] = 0.0
        T[k] = -W[k]
        H[k] = 1e-3
        if W[k] > 0.0:
            status = _advance(k, S, M, T, H, P, EV, HIST, CNT, ACC, 0.0, -1, False, task, cfg,
                              icfg, out)
        if status == OK and icfg[I_DECISION] == DEC_CYCLE:
            # one decision per beating cycle: start the episode on the Poincare section too
            status = _advance(k, S, M, T, H, P, EV, HIST, CNT, ACC, T[k] + cfg[C_MAX_CYCLE],
                              ph.R_MAX, False, task, cfg, icfg, out)
        T[k] = 0.0
        REW[k] = 0.0
        for i in range(TERMS.shape[1]):
            TERMS[k, i] = 0.0
        d[D_APEX] = math.nan
        d[D_NAPEX] = 0.0
        d[D_ERR] = math.nan
        d[D_SUCCESS] = math.nan
        d[D_DT] = 0.0
        sq = 0.0
    else:
        sq = _apply_action(A[k], PB[k], P[k], S[k], M[k], icfg, cfg)
        t0 = T[k]
        if icfg[I_DECISION] == DEC_CYCLE:
            status = _advance(k, S, M, T, H, P, EV, HIST, CNT, ACC, t0 + cfg[C_MAX_CYCLE],
                              ph.R_MAX, True, task, cfg, icfg, out)
        else:
            status = _advance(k, S, M, T, H, P, EV, HIST, CNT, ACC, t0 + cfg[C_DT], -1, True,
                              task, cfg, icfg, out)
        dt = T[k] - t0
        r_main = out[0]
        r_ctrl = 0.0 - task[T_W_CTRL] * sq * dt  # 0.0 - x: no negative zero
        r_light = 0.0 - task[T_W_LIGHT] * P[k, ph.I_] * out[4]
        TERMS[k, 0] = r_main
        TERMS[k, 1] = r_ctrl
        TERMS[k, 2] = r_light
        REW[k] = r_main + r_ctrl + r_light
        ACC[k, A_SUM_REWARD] += REW[k]
        CNT[k, K_NSTEP] += 1
        d[D_APEX] = out[2]
        d[D_NAPEX] = out[1]
        d[D_ERR] = out[3]
        d[D_DT] = dt
        if task[T_WINDOW] > 0:
            d[D_SUCCESS] = 1.0 if CNT[k, K_STREAK] >= task[T_WINDOW] else 0.0
        else:
            d[D_SUCCESS] = math.nan
    if status == OK and not _finite5(S[k]):
        status = ph.NONFINITE
    if status != OK and not _finite5(S[k]):
        # never hand out a non-finite observation: fall back to the state before the call
        for i in range(5):
            S[k, i] = s_prev[i]
        M[k, 0] = m_prev0
        M[k, 1] = m_prev1
    d[D_STATUS] = status
    d[D_CONTACT] = M[k, 1]
    d[D_LIT] = M[k, 0]
    d[D_I] = P[k, ph.I_]
    d[D_RP] = P[k, ph.R_P_]
    d[D_T] = T[k]
    _write_obs(k, S, M, HIST, CNT, OBS, obs_c, obs_s, icfg, cfg)


@pjit
def batch_run(JOB, A, S, M, T, H, P, PB, W, HIST, CNT, ACC, EV, OBS, REW, TERMS, DIAG, cfg, icfg,
              task, obs_c, obs_s):
    """Run the job of every env (skip, step or reset) in parallel over the cores."""
    for k in prange(JOB.shape[0]):
        _run_one(k, JOB, A, S, M, T, H, P, PB, W, HIST, CNT, ACC, EV, OBS, REW, TERMS, DIAG, cfg,
                 icfg, task, obs_c, obs_s)


@jit
def serial_run(JOB, A, S, M, T, H, P, PB, W, HIST, CNT, ACC, EV, OBS, REW, TERMS, DIAG, cfg, icfg,
               task, obs_c, obs_s):
    """The same as :func:`batch_run` on one core (the single env; small batches)."""
    for k in range(JOB.shape[0]):
        _run_one(k, JOB, A, S, M, T, H, P, PB, W, HIST, CNT, ACC, EV, OBS, REW, TERMS, DIAG, cfg,
                 icfg, task, obs_c, obs_s)
