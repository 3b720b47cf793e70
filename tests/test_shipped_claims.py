"""The claims of docs/controllers.md (and the README's results table) on the shipped fqi and
table policies, on the first seeds of the benchmark's list (its full 200 seeds: the sections
height_apex, period2_cycle and period1_apex of docs/benchmark.md)."""

from pathlib import Path

import numpy as np
import pytest

import lce_jump_env  # noqa: F401
from agents.lib.episodes import run_episodes
from agents.lib.registry import ConstantPolicy, EVAL_SEED
from agents.lib.stats import paired_bootstrap

MODELS = Path(__file__).resolve().parent.parent / "lce_jump_env" / "models"


def _model(name):
    d = MODELS / name
    if not d.is_dir():
        pytest.fail(f"{d} is not shipped")
    return lce_jump_env.load_policy(d)


def test_fqi_at_the_apex_jumps_higher_than_the_constant_and_than_fqi_per_cycle():
    """48 seeds: the apex-decision fqi above the best constant (a = +1) by far more than the
    issue's 10 %, paired, and above the cycle-decision fqi."""
    seeds = list(range(EVAL_SEED, EVAL_SEED + 48))
    apex = _model("fqi_height_apex")
    cycle = _model("fqi_height_cycle")
    assert apex.cols == [0, 2, 3, 4] and (apex.env_id, apex.env_kwargs) == ("LCEBalloonJumpHeightApex-v0", {})
    h = np.array([o.apex_mean for o in run_episodes(apex, seeds)])
    const = ConstantPolicy("best_constant", apex.env_id, apex.env_kwargs, [1.0], "a = +1")
    c = np.array([o.apex_mean for o in run_episodes(const, seeds)])
    hc = np.array([o.apex_mean for o in run_episodes(cycle, seeds)])
    d = paired_bootstrap(h, c, seed=0)
    assert d.low > 0.2 * c.mean(), (h.mean(), c.mean(), d)
    assert paired_bootstrap(h, hc, seed=0).low > 0, (h.mean(), hc.mean())


def test_the_period_2_table_policy_lands_true_period_2_where_the_best_constant_lands_half():
    """64 seeds of period2_cycle (from the chaos at I = 0.51): the shipped table policy lands
    (nearly) all on the period-2 orbit of a = -0.8 (its returns alternate: not period 1, which
    the task's criterion would also count), the best constant (a = -0.8) about half; paired."""
    from scipy.stats import binomtest

    from lce_jump_env.control.controllers import rollout

    pol = _model("table_period2_cycle")
    assert not pol.needs_simulator and (pol.env_id, pol.env_kwargs) == ("LCEBalloonJumpPeriod2Cycle-v0", {})
    seeds0, n = EVAL_SEED, 64
    eps = rollout(pol.env_id, pol.batch(n), seeds0, n, env_kwargs=pol.env_kwargs)
    s = np.array([bool(e.success) for e in eps])
    alternating = np.array([np.abs(np.diff(e.apex[-10:])).min() > 0.5 for e in eps])
    assert s.mean() >= 0.9, s.mean()
    assert alternating[s].all()

    class Const:
        def reset(self, seeds):
            pass

        def act_batch(self, obs, infos=None):
            return np.full((len(obs), 1), -0.8)

    c = np.array([bool(e.success) for e in rollout(pol.env_id, Const(), seeds0, n,
                                                    env_kwargs=pol.env_kwargs)])
    assert 0.2 < c.mean() < 0.8, c.mean()
    only_t, only_c = int((s & ~c).sum()), int((c & ~s).sum())
    assert binomtest(only_t, only_t + only_c).pvalue < 0.01, (only_t, only_c)


def test_the_apex_table_policy_reaches_period_1_from_the_chaos_also_under_sensor_noise():
    """64 seeds of period1_apex (from the chaos, one decision per apex): the shipped apex table
    policy lands (nearly) all on the period-1 orbit, at 1e-4 sensor noise too (on every measured
    channel, the apex record it reads the height from included: 64 of 64 measured; at 1e-3, not
    tested here, 58 of 64), where a = 0 lands none; the cycle section's table keeps about 2/3 at
    1e-4 (the 0.1 benchmark of the cycle table)."""
    pol = _model("table_period1_apex")
    assert not pol.needs_simulator and (pol.env_id, pol.env_kwargs) == ("LCEBalloonJumpApex-v0", {})
    assert pol.sensor_noise is not None  # its filter predicts phi when phi is not observed
    seeds = list(range(EVAL_SEED, EVAL_SEED + 64))
    s = np.array([bool(o.success) for o in run_episodes(pol, seeds)])
    n4 = np.array([bool(o.success) for o in run_episodes(pol, seeds, env_kwargs={"obs_noise": 1e-4})])
    blind = np.array([bool(o.success) for o in run_episodes(pol, seeds[:32],
                                                            env_kwargs={"observe_phi": False})])
    assert blind.mean() >= 0.85, blind.mean()
    const = ConstantPolicy("best_constant", pol.env_id, {"decision": "apex"}, [0.0], "a = 0")
    c = np.array([bool(o.success) for o in run_episodes(const, seeds)])
    assert c.sum() == 0
    assert s.mean() >= 0.9, s.mean()
    assert n4.mean() >= 0.85, n4.mean()


def test_under_the_honest_sensor_the_apex_record_is_no_better_than_the_noisy_state():
    """The apex policy reads the height from the apex record. While the env left that record
    exact, it kept 1e-3 noise where reading y from the noisy state did not (the claim this test
    made before). With the record noised as the height sensor noises y, the two are about equal
    (32 benchmark seeds, measured: 32 and 32 of 32 at 1e-4, 29 and 28 at 1e-3): the apex section
    and the filter (the height filtered on the table's prediction) keep the noise, the record
    does not."""
    from lce_jump_env.control.beattable import TableLookahead
    from lce_jump_env.control.controllers import rollout
    from lce_jump_env.plant import OBS_CENTER, OBS_SCALE

    pol = _model("table_period1_apex")

    class NoisyY(TableLookahead):
        def section_state(self, obs):
            x = super().section_state(obs)
            x[:, 0] = obs[:, 0].astype(np.float64) * OBS_SCALE[0] + OBS_CENTER[0]
            return x

    def rate(ctrl, noise):
        eps = rollout(pol.env_id, ctrl, EVAL_SEED, 32,
                      env_kwargs={**pol.env_kwargs, "obs_noise": noise})
        return np.mean([bool(e.success) for e in eps])

    def noisy_y():
        return NoisyY(pol.table, pol._fvi, pol.hold_q, pol.sensor_noise)

    assert rate(noisy_y(), 1e-4) >= 0.85
    record, blurred = rate(pol.batch(32), 1e-3), rate(noisy_y(), 1e-3)
    assert record >= 0.85 and blurred >= 0.8 and abs(record - blurred) <= 0.15, (record, blurred)


@pytest.mark.parametrize("name", ["table_period1_apex", "table_period2_cycle", "fqi_height_cycle",
                                  "fqi_height_apex", "ppo_chaotic", "ppo_orbit_hold",
                                  "ppo_orbit_hold_apex"])
def test_the_policies_that_reach_the_goals_trained_within_the_budget(name):
    """The policy each of the issue's goals is reached by trained in at most 60 minutes, by the
    wall time its run recorded (a table's with the fvi value it is built on)."""
    from agents.lib.provenance import BUDGET_MINUTES, training_time

    t = training_time(MODELS / name)
    assert t["policy"] and t["total_minutes"] <= BUDGET_MINUTES, t


#: shipped policies over the 60-minute budget as their runs recorded it, and why (docs/controllers.md
#: says so): the adaptive table's last step (its identification and orbit tables, 14.7 min) ran at
#: a load average of 12-14 on the 2 cores, on top of fvi (39.5 min) and the beat table (7.4 min)
OVER_BUDGET = {"table_adaptive_period1_apex"}


def test_every_shipped_policy_trained_within_the_budget():
    """docs/controllers.md: every shipped policy trained in at most 60 minutes but the ones named
    in OVER_BUDGET (the superseded r-max table, trained for 74, is no longer shipped)."""
    from agents.lib.provenance import BUDGET_MINUTES, training_time

    times = [training_time(d) for d in sorted(MODELS.iterdir()) if (d / "meta.json").is_file()]
    over = {t["name"] for t in times if t["policy"] and t["total_minutes"] > BUDGET_MINUTES}
    assert over == OVER_BUDGET, over
    assert all(t["total_minutes"] <= 1.1 * BUDGET_MINUTES for t in times if t["name"] in over)
    assert sum(t["policy"] for t in times) == 19  # with ppo_orbit_hold(_apex), fqi_family_height_apex, table_adaptive_period1_apex, table_scan_period2_cycle
