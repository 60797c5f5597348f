"""The scenario loader: the paper's file verbatim, overrides, and one-line errors."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from avs_cli.errors import ScenarioError
from avs_cli.experiment.scenario import load_resolved_yaml, load_scenario, resolved_yaml, scenario_from_yaml

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
PAPER = SCENARIOS / "hosoda1998.yaml"


def write(tmp_path, mapping):
    path = tmp_path / "s.yaml"
    path.write_text(yaml.safe_dump(mapping))
    return path


def paper_raw():
    return yaml.safe_load(PAPER.read_text())


def test_the_paper_scenario_carries_the_papers_matrices_and_gains_verbatim():
    s = load_scenario(PAPER)
    assert np.asarray(s.controller.J_a0).tolist()[3] == [-5, 1, 1, 1, 1, 1]
    assert np.asarray(s.controller.J_x0).shape == (8, 6)
    np.testing.assert_allclose(np.diag(s.K_a_matrix()), [0.03, 0.03, 0.8, 1.5])
    np.testing.assert_allclose(s.K_x_matrix(), 0.001 * np.eye(8))
    assert (s.estimator.kind, s.estimator.rho_a, s.estimator.W0) == ("fixed", 1.0, 1.0)
    starts = [(m.start_s, m.end_s) for m in s.target.motions]
    assert starts == [(4, 17), (27, 36), (46, 52), (62, 74)]


@pytest.mark.parametrize("name", sorted(p.name for p in SCENARIOS.glob("*.yaml")))
def test_every_shipped_scenario_loads(name):
    load_scenario(SCENARIOS / name)


def test_the_resolved_scenario_round_trips_through_yaml():
    s = load_scenario(PAPER)
    again = scenario_from_yaml(resolved_yaml(s))
    assert again == s


@pytest.mark.parametrize("path", sorted(SCENARIOS.rglob("*.yaml")), ids=lambda p: p.relative_to(SCENARIOS).as_posix())
def test_libyamls_loader_gives_what_safe_load_gives(path):
    # the re-run parses a log's embedded scenario (resolved_yaml's output) with libyaml's loader
    texts = [path.read_text()]
    if path.parent == SCENARIOS:
        texts.append(resolved_yaml(load_scenario(path)))
    for text in texts:
        assert load_resolved_yaml(text) == yaml.safe_load(text)


def test_a_set_override_goes_through_the_same_validation():
    s = load_scenario(PAPER, ["controller.K_a=[0.05,0.05,0.8,1.5]"])
    np.testing.assert_allclose(np.diag(s.K_a_matrix()), [0.05, 0.05, 0.8, 1.5])
    with pytest.raises(ScenarioError, match=r"controller.K_a: must be positive definite"):
        load_scenario(PAPER, ["controller.K_a=[0.05,-0.05,0.8,1.5]"])


def test_an_index_override_sets_one_element():
    raw = paper_raw()
    raw["controller"]["K_a"] = [0.03, 0.03, 0.8, 1.5]
    s = load_scenario(PAPER, ["controller.K_a[0]=0.1"])
    assert s.K_a_matrix()[0, 0] == pytest.approx(0.1)


def test_an_unknown_key_names_the_file_and_the_field(tmp_path):
    raw = paper_raw()
    raw["controller"]["K_z"] = 1
    with pytest.raises(ScenarioError, match=r"s\.yaml: controller\.K_z: unknown key"):
        load_scenario(write(tmp_path, raw))


def test_a_wrongly_shaped_initial_jacobian_is_rejected(tmp_path):
    raw = paper_raw()
    raw["controller"]["J_a0"] = raw["controller"]["J_a0"][:3]
    with pytest.raises(ScenarioError, match=r"controller.J_a0: must be 4x6, got 3x6"):
        load_scenario(write(tmp_path, raw))


def test_k_a_must_have_four_values_or_be_4x4():
    with pytest.raises(ScenarioError, match=r"controller.K_a: must be a number, 4 values or a 4x4 matrix"):
        load_scenario(PAPER, ["controller.K_a=[1,2,3]"])


def test_a_non_positive_period_is_rejected():
    with pytest.raises(ScenarioError, match=r"--set period_s: must be >= 0.001, got 0"):
        load_scenario(PAPER, ["period_s=0"])


def test_a_motion_that_ends_after_the_run_is_an_impossible_duration():
    with pytest.raises(ScenarioError, match=r"target.motions\[3\]: ends at 74.0 s, after the run ends"):
        load_scenario(PAPER, ["duration_s=70"])


def test_a_motion_that_ends_before_it_starts_is_rejected():
    with pytest.raises(ScenarioError, match=r"end_s .* must be after start_s"):
        load_scenario(PAPER, ["target.motions=[{kind: translate, axis: right, amount: 0.1, start_s: 5, end_s: 4}]"])


def test_a_missing_file_is_one_line():
    with pytest.raises(ScenarioError, match=r"no such scenario file"):
        load_scenario(Path("does/not/exist.yaml"))


def test_invalid_yaml_names_the_line(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("name: x\ncontroller: [unclosed\n")
    with pytest.raises(ScenarioError, match=r"bad.yaml: not valid YAML at line"):
        load_scenario(path)


def test_a_malformed_set_says_what_form_it_takes():
    with pytest.raises(ScenarioError, match=r"expected KEY.PATH=VALUE"):
        load_scenario(PAPER, ["controller.K_a"])


def test_an_rls_forgetting_factor_above_one_is_rejected():
    with pytest.raises(ScenarioError, match=r"forgetting factor must be in \(0, 1\]"):
        load_scenario(PAPER, ["estimator.kind=rls", "estimator.rho_a=1.5"])
