"""avs compare: gain sets from files and grids, verdict rules, open-loop comparison."""

import json

import numpy as np
import pytest
from testkit import PAPER, TINY

from avs_cli.errors import ScenarioError
from avs_cli.experiment.compare import (
    GainSet,
    compare_offline,
    grid_gain_sets,
    load_gain_file,
    parse_grid,
    reversals,
    run_specs,
    validate,
    verdict,
)
from avs_cli.experiment.scenario import load_scenario
from avs_cli.experiment.trace import Trace


def test_a_grid_axis_splits_its_values_at_top_level_commas():
    assert parse_grid("controller.K_a[0]=0.01,0.03,0.1") == ("controller.K_a[0]", ["0.01", "0.03", "0.1"])
    assert parse_grid("controller.K_a=[1,2,3,4],[5,6,7,8]")[1] == ["[1,2,3,4]", "[5,6,7,8]"]


def test_several_grids_multiply():
    sets = grid_gain_sets(["controller.K_a[0]=0.01,0.1", "controller.law=eq5,eq13,eq14"])
    assert len(sets) == 6
    assert sets[0] == GainSet("K_a[0]=0.01 law=eq5", ("controller.K_a[0]=0.01", "controller.law=eq5"))


def test_a_malformed_grid_is_a_scenario_error():
    with pytest.raises(ScenarioError, match="--grid"):
        parse_grid("controller.K_a[0]")


def test_a_gain_file_maps_key_paths_to_values_with_an_optional_label(tmp_path):
    path = tmp_path / "fast.yaml"
    path.write_text("label: fast\ncontroller.K_a: [0.05, 0.05, 0.8, 1.5]\ncontroller.K_x: 0.002\n")
    assert load_gain_file(path) == GainSet("fast", ("controller.K_a=[0.05, 0.05, 0.8, 1.5]", "controller.K_x=0.002"))


def test_every_gain_set_is_validated_before_any_run(tmp_path):
    with pytest.raises(ScenarioError, match=r"\[bad\].*controller.K_a"):
        validate(PAPER, TINY, [GainSet("ok", ()), GainSet("bad", ("controller.K_a=[1,2]",))])


def test_reversals_count_sign_changes_beyond_the_tolerance_only():
    e = np.array([0.0, 2.0, 0.5, -0.5, -2.0, 3.0, -3.0, 0.1])
    assert reversals(e, 1.0) == 3
    assert reversals(np.array([0.5, -0.5, 0.5]), 1.0) == 0


def _trace(affine):
    k = len(affine)
    z = np.zeros(k)
    return Trace(t_s=np.arange(k) * 0.033, affine=np.asarray(affine, float), point_error_px=np.zeros((k, 4)),
                 command=np.zeros((k, 6)), command_applied=np.zeros((k, 6)), clipped=z.astype(bool),
                 lost=np.zeros((k, 4), bool), scores=np.zeros((k, 4)), J_a_err=z, J_x_err=z, J_a_norm=z + 1,
                 J_x_norm=z + 1)


@pytest.fixture(scope="module")
def tiny():
    return load_scenario(PAPER, TINY)


def test_the_verdicts_follow_their_documented_rules(tiny):
    calm = _trace([[0.0, 0.0, 1.0, 0.0]] * 61)
    good = {"outcome": "completed", "estimate_diverging": False, "tracker_lost_any": False,
            "phases": [{"back": True}, {"back": True}]}
    assert verdict(good, calm, tiny, None) == "tracked"
    assert verdict({**good, "phases": [{"back": True}, {"back": False}]}, calm, tiny, None) == "sluggish"
    assert verdict({**good, "tracker_lost_any": True}, calm, tiny, None) == "lost track"
    assert verdict({**good, "outcome": "diverged at t = 1.00 s"}, calm, tiny, None) == "diverged"
    assert verdict(None, None, tiny, "boom") == "diverged"
    swinging = _trace([[5.0 * (-1) ** k, 0.0, 1.0, 0.0] for k in range(61)])
    assert verdict(good, swinging, tiny, None) == "oscillating"


def test_gain_sets_become_run_specs_named_after_their_labels_each_validated():
    specs = run_specs(PAPER, [GainSet("paper", ()), GainSet("fast K", ("controller.K_a[0]=0.3",))], TINY)
    assert [s.run_id for s in specs] == ["00-paper", "01-fast_K"]
    assert specs[1].scenario["controller"]["K_a"][0] == 0.3 and specs[1].source.endswith("[fast K]")
    with pytest.raises(ScenarioError, match=r"\[bad\].*controller.K_a"):
        run_specs(PAPER, [GainSet("bad", ("controller.K_a=[1,2]",))], TINY)


def test_an_offline_comparison_is_labelled_open_loop_everywhere(tiny_logs, tmp_path):
    sets = [GainSet("paper", ()), GainSet("fast", ("controller.K_a=[0.3, 0.3, 0.8, 1.5]",))]
    rows = compare_offline(tiny_logs("eq14"), sets, tmp_path / "cmp")
    assert [r.verdict for r in rows] == ["open loop", "open loop"]
    doc = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    assert doc["mode"].startswith("open loop")
    assert doc["gain_sets"][0]["open_loop"]["command_applied_vs_recorded"]["whole_run"]["peak"]["E2"] == 0.0
    assert doc["gain_sets"][1]["open_loop"]["command_applied_vs_recorded"]["whole_run"]["peak"]["E2"] > 0.0
    assert "OPEN LOOP" in (tmp_path / "cmp" / "compare.md").read_text()
    assert (tmp_path / "cmp" / "overlay.png").stat().st_size > 0


def test_planning_a_closed_loop_comparison_leaves_matplotlib_to_the_figure_process():
    # the command's client plans while the workers' server imports the simulation: matplotlib
    # in the client (~0.3 s) would delay the first run; the overlay is drawn where it is loaded
    import subprocess
    import sys

    code = ("import sys; from avs_cli.experiment.compare import grid_gain_sets, run_specs, validate;"
            f"from pathlib import Path; p = Path({str(PAPER)!r}); s = grid_gain_sets(['controller.K_a[0]=0.01,0.1']);"
            f"validate(p, {TINY!r}, s); run_specs(p, s, {TINY!r});"
            "print(sorted(m for m in sys.modules if m.startswith('matplotlib'))[:3])")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    assert done.stdout.strip() == "[]", done.stdout


def test_the_closed_loop_overlay_is_drawn_from_the_series_the_runs_sent_back(tmp_path):
    from avs_cli.experiment.compare import compare_closed_loop

    sets = [GainSet("slow", ("controller.K_a[0]=0.01",)), GainSet("paper", ())]
    rows = compare_closed_loop(PAPER, sets, tmp_path / "cmp", base=TINY, jobs=2)
    doc = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    for row, rec in zip(rows, doc["gain_sets"]):
        assert row.series is not None and row.series.affine.shape == (len(row.series.t_s), 4)
        assert rec["oscillation_reversals"] == row.oscillation_reversals is not None
    assert (tmp_path / "cmp" / "overlay.png").stat().st_size > 0
