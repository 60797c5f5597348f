"""``avs bench``: where the time of a control tick goes."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from avs_cli.cli import app
from avs_cli.cli.common import expected_errors, out


def bench_scenario(path: Path, overrides: list[str], duration_s: float):
    """The scenario at ``path`` with ``overrides``, cut to ``duration_s``: the motions that fit
    in it, and no expectations (a benchmark judges nothing, and they may name phases cut off)."""
    from avs_cli.experiment.scenario import load_scenario, scenario_from_mapping

    raw = load_scenario(path, overrides).model_dump(mode="json", by_alias=True)
    raw["duration_s"] = duration_s
    raw["target"]["motions"] = [m for m in raw["target"]["motions"] if m["end_s"] <= duration_s]
    raw["expect"] = []
    return scenario_from_mapping(raw, str(path))  # validated again


@app.command("bench")
@expected_errors
def bench(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML.")] = Path("scenarios/hosoda1998.yaml"),
    duration: Annotated[float, typer.Option(help="Seconds of simulated time to run.")] = 20.0,
    set_: Annotated[list[str] | None, typer.Option("--set", "-s", help="Scenario override KEY.PATH=VALUE.")] = None,
    json_out: Annotated[Path | None, typer.Option("--json", help="Also write the figures as JSON.")] = None,
) -> None:
    """Benchmark the live loop: median ms per tick by stage and the speed as a multiple of real time."""
    from rich.table import Table

    from avs_cli.experiment.bench import (
        benchmark,  # lazy: pybullet and matplotlib (see avs_cli.cli)
    )
    s = bench_scenario(scenario, set_ or [], duration)
    result = benchmark(s)
    table = Table(
        title=f"avs bench {s.name} ({result['image']}, {result['renderer']} renderer, {result['ticks']} ticks)"
    )
    table.add_column("stage")
    table.add_column("median ms / tick", justify="right")
    table.add_column("mean ms / tick", justify="right")
    for k, v in result["median_ms"].items():
        table.add_row(k, f"{v:.3f}", f"{result['mean_ms'][k]:.3f}")
    table.add_row("[bold]loop (sum)[/]", f"[bold]{result['loop_ms_sum_of_medians']:.2f}[/]",
                  f"[bold]{result['loop_ms_sum_of_means']:.2f}[/]")
    out.print(table)
    out.print(f"real-time factor: {result['real_time_factor']:.2f}x (wall, incl. start-up), "
              f"{result['real_time_factor_from_medians']:.2f}x (from medians); "
              f"log: {result['log_bytes_per_tick'] / 1024:.1f} KiB per tick")
    if json_out:
        json_out.write_text(json.dumps(result, indent=2) + "\n")
