"""The batch's sweep figures: what is drawn against what, and that they are written."""

import textwrap
from pathlib import Path

from testkit import PAPER

from avs_cli.experiment import batch
from avs_cli.experiment.sweep import plan


def _plan(tmp_path: Path, body: str):
    path = tmp_path / "s.yaml"
    path.write_text(f"sweep: s\nbase: {PAPER}\n" + textwrap.dedent(body))
    return plan([path], ())


def _aggregates(p) -> list[dict]:
    # one aggregate per parameter set, its metric a known function of the parameters
    out = []
    for run in p.targets[0].runs:
        params = dict(run.params)
        value = sum(float(v) for v in params.values())
        out.append({"target": "s", "group": run.group, "label": run.label, "params": params, "runs": 3,
                    "metrics": {m: {"mean": value, "std": 0.1} for m in batch.FIGURE_METRICS}})
    return out


def test_zipped_parameters_make_one_figure_with_one_line_through_every_point(tmp_path):
    p = _plan(tmp_path, """\
        zip:
          controller.K_a[0]: [0.01, 0.1, 0.3]
          controller.K_a[1]: [0.02, 0.2, 0.6]
        """)
    [figure] = batch.figure_plan(p, _aggregates(p))
    assert figure.key == "controller.K_a[0]" and "with controller.K_a[1]" in figure.title
    [(label, series)] = figure.lines
    x, y, _ = series["all.peak_point_error_px"]
    assert label == "all" and x == (0.01, 0.1, 0.3)
    assert y == tuple(a + b for a, b in ((0.01, 0.02), (0.1, 0.2), (0.3, 0.6)))
    assert figure.log_x  # 0.01 to 0.3: a factor of 30


def test_a_grid_makes_a_figure_per_parameter_with_a_line_per_value_of_the_other(tmp_path):
    p = _plan(tmp_path, """\
        grid:
          controller.rate_limit: [0.2, 0.3]
          controller.null_damping: [4, 6, 8]
        """)
    figures = batch.figure_plan(p, _aggregates(p))
    assert [f.key for f in figures] == ["controller.rate_limit", "controller.null_damping"]
    assert [len(f.lines) for f in figures] == [3, 2]
    assert not any(f.log_x for f in figures)


def test_the_figures_are_drawn_in_other_processes_and_written_whole(tmp_path):
    p = _plan(tmp_path, """\
        grid:
          controller.rate_limit: [0.2, 0.3]
          controller.null_damping: [4, 6]
        """)
    out = tmp_path / "batch"
    out.mkdir()
    made = batch.sweep_figures(p, _aggregates(p), out)
    assert made == ["figures/s-controller_rate_limit.png", "figures/s-controller_null_damping.png"]
    for name in made:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (out / name).stat().st_size > 5_000
    assert sorted(q.name for q in (out / "figures").iterdir()) == sorted(Path(m).name for m in made)  # no temp left
