"""The GitHub workflows say what the project runs: their avs command lines plan without error,
and the nightly jobs hold within their time, so neither can drift from the code."""

from __future__ import annotations

import shlex
from pathlib import Path

import yaml

from avs_cli.experiment.sweep import plan

ROOT = Path(__file__).resolve().parents[1]
WORKFLOWS = ROOT / ".github" / "workflows"


def _steps(name: str) -> dict[str, list[dict]]:
    doc = yaml.safe_load((WORKFLOWS / name).read_text())
    return {job: spec["steps"] for job, spec in doc["jobs"].items()}


def _avs_lines(steps: list[dict]) -> list[list[str]]:
    return [shlex.split(line) for s in steps for line in s.get("run", "").splitlines()
            if line.strip().startswith("avs ")]


def test_the_nightly_batch_plans_and_leaves_the_study_to_its_own_workflow(monkeypatch):
    monkeypatch.chdir(ROOT)
    (batch,) = [argv for argv in _avs_lines(_steps("experiments.yml")["experiments"]) if argv[1] == "batch"]
    targets = [Path(a) for a in batch[2:] if not a.startswith("-") and batch[batch.index(a) - 1] not in
               ("--exclude", "-x", "--junit", "--out", "-o")]
    excludes = [batch[i + 1] for i, a in enumerate(batch) if a in ("--exclude", "-x")]
    nightly = plan(targets, excludes)
    assert not any("study" in Path(r.source).parts for r in nightly.runs)
    # the nightly job's 180 minutes hold it: at most 200 paper runs' work (one is ~13 s of one core)
    assert paper_runs(nightly.runs) < 200
    assert paper_runs(plan(targets).runs) - paper_runs(nightly.runs) > 300  # the study job's


def paper_runs(runs) -> float:
    """A plan's work in paper runs (84 s at 512x512): simulated time, and pixels for most of a tick."""
    total = 0.0
    for r in runs:
        camera = r.scenario.get("camera", {})
        pixels = camera.get("width_px", 512) * camera.get("height_px", 512)
        total += float(r.scenario.get("duration_s", 84.0)) / 84.0 * (0.3 + 0.7 * pixels / 512**2)
    return total


def test_the_study_job_regenerates_the_page_and_compares_it():
    doc = yaml.safe_load((WORKFLOWS / "experiments.yml").read_text())
    assert doc["jobs"]["study"]["timeout-minutes"] <= 180
    assert ["avs", "study", "--check", "--quiet"] in _avs_lines(_steps("experiments.yml")["study"])
