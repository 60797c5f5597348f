"""Many gain sets over one log as stacked arrays equal one servo_update per set and tick."""

import numpy as np
import pytest

from avs_cli.experiment import offline_batch
from avs_cli.experiment.reprocess import STEP_FIELDS, reprocess, reprocess_many

#: different gains, limits, damping, estimators (fixed and RLS), laws and a tracker change:
#: several structure groups, each stacked, plus the sets that run alone
SETS = [
    [],
    ["controller.K_a=[0.3, 0.3, 0.8, 1.5]"],
    ["controller.K_x=0.01"],
    ["controller.null_damping=0"],
    ["controller.rate_limit=0.05", "controller.limit_mode=clip"],
    ["controller.rate_limit=0.02"],
    ["controller.rcond=0.01"],
    ["estimator.rho_a=0.9", "estimator.W0=2.0"],
    ["estimator.min_command_norm=0.05"],
    ["estimator.kind=rls", "estimator.rho_a=0.99"],
    ["estimator.kind=rls", "estimator.rho_a=0.98", "estimator.rho_x=0.99"],
    ["controller.law=eq13"],
    ["controller.law=eq13", "controller.K_a=[0.1, 0.1, 0.5, 1.0]", "controller.k_r=[0.01, 0, 0, 0, 0, -0.01]"],
    ["controller.law=eq5", "controller.K_x=0.02"],
    ["controller.law=eq5", "controller.K_x=0.05"],
    ["tracker.subpixel=false"],
]


def assert_same_steps(a_steps, b_steps, label):
    assert len(a_steps) == len(b_steps), label
    worst = 0.0
    for a, b in zip(a_steps, b_steps):
        for name in STEP_FIELDS:
            x, y = getattr(a, name), getattr(b, name)
            xa, ya = np.asarray(x), np.asarray(y)
            if xa.dtype.kind == "f" or ya.dtype.kind == "f":
                assert xa.shape == ya.shape, (label, a.step, name)
                scale = np.maximum(1.0, np.abs(ya))
                both_nan = np.isnan(xa) & np.isnan(ya)
                delta = np.where(both_nan, 0.0, np.abs(xa - ya) / scale)
                worst = max(worst, float(np.max(delta)) if delta.size else 0.0)
                assert np.all(delta <= 1e-12), (label, a.step, name, float(np.max(delta)))
            else:
                assert xa.shape == ya.shape and xa.tobytes() == ya.tobytes(), (label, a.step, name)
    return worst


def test_stacked_gain_sets_equal_one_servo_update_per_set_to_1e_12(tiny_logs):
    log = tiny_logs("eq14")
    recorded, _, _, stacked = reprocess_many(log, SETS)
    _, _, _, alone = reprocess_many(log, SETS, stacked=False)
    assert len(recorded) == 61
    for overrides, a, b in zip(SETS, stacked, alone):
        assert a.error is None and b.error is None
        assert_same_steps(a.steps, b.steps, overrides)
        # the commands without the records are the same numbers
        assert np.array_equal(a.command_applied, np.asarray([s.command_applied for s in a.steps]))
        assert np.array_equal(a.command, np.asarray([s.command for s in a.steps]))
    # the paper's structure ran stacked (several sets per group), not one by one
    stacked_parts = [p for run in stacked for p in run._history.parts if isinstance(p, offline_batch.Stacked)]
    assert len(stacked_parts) >= 12
    # and one set through the single re-run (its own driver) agrees too
    single = reprocess(log, SETS[1], write_log=False, out_dir=log.parent / "single-k-a")
    assert_same_steps(stacked[1].steps, single.steps, "reprocess")


def test_a_set_the_monitor_stops_leaves_the_stack_and_matches_its_single_rerun(tmp_path):
    from testkit import PAPER, TINY

    from avs_cli.experiment.run import run_scenario
    from avs_cli.experiment.scenario import load_scenario

    try:
        scenario = load_scenario(PAPER, TINY + ["recovery.monitor.clipped_streak_ticks=3"])
    except Exception as error:  # noqa: BLE001 - a tree without the monitor has nothing to stop
        pytest.skip(f"no divergence monitor in this scenario model: {error}")
    log = run_scenario(scenario, tmp_path / "run", figures=False).log_path
    sets = [[], ["controller.K_a=[3.0, 3.0, 8.0, 15.0]", "controller.rate_limit=0.01"],
            ["controller.K_a=[0.06, 0.06, 0.8, 1.5]"], ["controller.rate_limit=0.005"]]
    _, _, _, stacked = reprocess_many(log, sets)
    _, _, _, alone = reprocess_many(log, sets, stacked=False)
    reasons = [{s.safe_stop_reason for s in run.steps} - {""} for run in alone]
    assert any(r == {"clipped_streak"} for r in reasons), reasons  # the test exercises a stop
    for overrides, a, b in zip(sets, stacked, alone):
        assert_same_steps(a.steps, b.steps, overrides)


def test_gain_only_sets_take_the_probes_estimate_the_bits_of_their_single_reruns(tiny_logs, monkeypatch):
    # sets that differ only in gains share their estimator: the stack holds the probe's own
    # eq. (4) update, so each set's Ĵ is the very numbers its single re-run computes
    log = tiny_logs("eq14")
    gains = [[], ["controller.K_a=[0.3, 0.3, 0.8, 1.5]"], ["controller.K_x=0.01"], ["controller.rate_limit=0.05"]]
    groups = []
    start = offline_batch.StackedGroup._start_segment

    def recording(self):
        start(self)
        groups.append(self.from_probe)

    monkeypatch.setattr(offline_batch.StackedGroup, "_start_segment", recording)
    _, _, _, stacked = reprocess_many(log, gains)
    _, _, _, alone = reprocess_many(log, gains, stacked=False)
    assert groups and all(groups)
    for a, b in zip(stacked, alone):
        for x, y in zip(a.steps, b.steps):
            assert x.J_a_hat.tobytes() == y.J_a_hat.tobytes() and x.J_x_hat.tobytes() == y.J_x_hat.tobytes()
    # a set with its own estimator parameters: the stacked update, set by set
    groups.clear()
    reprocess_many(log, [[], ["estimator.rho_a=0.9"]])
    assert groups and not any(groups)
