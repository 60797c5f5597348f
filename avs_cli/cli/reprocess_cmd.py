"""``avs reprocess``: a recorded log's images through changed servo parameters, open loop."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from avs_cli.cli import app
from avs_cli.cli.common import console, expected_errors, out, progress_bar
from avs_cli.errors import ScenarioError


@app.command("reprocess")
@expected_errors
def reprocess_command(
    log: Annotated[Path, typer.Argument(
        help="A log written by avs run (log.mcap), or with --image-topic a ROS 1/ROS 2 bag or MCAP avs did not "
             "write.")],
    set_: Annotated[
        list[str] | None,
        typer.Option("--set", "-s", metavar="KEY.PATH=VALUE",
                     help="Override a servo parameter (controller, estimator, tracker, features, "
                          "tolerances), e.g. --set controller.K_a='[0.05,0.05,0.8,1.5]'. Repeatable."),
    ] = None,
    out_dir: Annotated[
        Path | None, typer.Option("--out", "-o", help="Output folder [default: next to LOG, reprocess-<hash>].")
    ] = None,
    no_log: Annotated[bool, typer.Option(
        "--no-log",
        help="Skip the reprocess log: diff.json only (decodes only the images and the recorded steps).")] = False,
    figure: Annotated[
        bool | None,
        typer.Option("--figure/--no-figure", help="Draw diff.png [default: with the log, not with --no-log]."),
    ] = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar and no table.")] = False,
    force: Annotated[
        bool, typer.Option("--force", help="Replace an existing non-empty --out folder (when done).")
    ] = False,
    image_topic: Annotated[
        str | None, typer.Option("--image-topic", help="A bag avs did not write: its sensor_msgs/Image topic "
                                                       "(mono8, rgb8, bgr8). Needs --joint-topic and --setup.")
    ] = None,
    joint_topic: Annotated[
        str | None, typer.Option("--joint-topic", help="With --image-topic: its sensor_msgs/JointState topic.")
    ] = None,
    setup: Annotated[
        Path | None, typer.Option("--setup", help="With --image-topic: joints, Ĵ(0), gains and points (YAML).")
    ] = None,
) -> None:
    """Re-run the recorded images through the same servo step with changed parameters, OPEN
    LOOP: the estimator is fed the recorded applied commands; the new commands are
    counterfactual (what these parameters would have commanded at each recorded view).
    Writes a log in LOG's format (reprocess.mcap, reprocess_rosbag2/ or reprocess.bag: the
    recorded ticks unchanged plus the re-run's steps on /reprocess/step), scenario.yaml,
    diff.json and diff.png."""
    from avs_cli.experiment.inputs import log_path
    from avs_cli.experiment.reprocess import (  # lazy (see avs_cli.cli)
        recorded_scenario,
        reprocess,
    )

    log_path(log)  # before anything opens it (a FIFO or a device would block the read)
    overrides = set_ or []
    if image_topic is not None or joint_topic is not None or setup is not None:
        _foreign(log, image_topic, joint_topic, setup, overrides, out_dir, no_log, quiet)
        return
    _, recorded = recorded_scenario(log)
    with progress_bar(f"avs reprocess {log.name}", recorded.n_ticks, enabled=not quiet) as progress:
        result = reprocess(log, overrides, out_dir=out_dir, progress=progress, write_log=not no_log,
                           figure=figure, force=force)
    diff = result.diff
    if not quiet:
        out.print(f"open loop re-run of {log.name}: {diff['ticks']} ticks, "
                  f"{'identical to the recording' if diff['identical'] else 'differs from the recording'}")
        for name, f in diff["fields"].items():
            if f["ticks_differing"]:
                largest = f["max_abs_difference"]
                out.print(f"  {name}: {f['ticks_differing']} ticks differ"
                          + ("" if largest is None else f", max |Δ| {largest:.3g}"))
        peak = diff["command_applied"]["whole_run"]["peak"]
        out.print("  counterfactual - recorded applied command, peak per joint "
                  f"({diff['joint_unit']} per tick): " + ", ".join(f"{j} {v:.3g}" for j, v in peak.items()))
        out.print(f"outputs: {result.out_dir}")
    if diff["stopped"]:
        console.print(f"[yellow]{diff['stopped']}[/]")


def _foreign(bag: Path, image_topic: str | None, joint_topic: str | None, setup: Path | None,
             overrides: list[str], out_dir: Path | None, no_log: bool, quiet: bool) -> None:
    """A bag avs did not write (ROS 1, ROS 2 or plain MCAP), open loop over its images."""
    from avs_cli.experiment.foreign import reprocess_foreign  # lazy (see avs_cli.cli)

    if image_topic is None or joint_topic is None or setup is None:
        raise ScenarioError("a foreign bag needs all three of --image-topic, --joint-topic and --setup")
    with progress_bar(f"avs reprocess {bag.name}", 0, enabled=not quiet, unit="images") as progress:
        result = reprocess_foreign(bag, image_topic, joint_topic, setup, overrides, out_dir=out_dir,
                                   progress=progress, write_log=not no_log)
    diff = result.diff
    if not quiet:
        out.print(f"open loop re-run of {bag.name} ({image_topic}, {joint_topic}): {diff['ticks']} images, "
                  f"{diff['ticks_tracker_lost']} with a template lost, {diff['ticks_rate_limited']} rate-limited")
        for key, text in (("recorded_motion", "recorded joint increments"),
                          ("command_applied", "counterfactual - recorded increment")):
            peak = diff[key]["peak"]
            out.print(f"  {text}, peak per joint ({diff['joint_unit']} per tick): "
                      + ", ".join(f"{j} {'-' if v is None else f'{v:.3g}'}" for j, v in peak.items()))
        out.print(f"outputs: {result.out_dir}")
    if diff["stopped"]:
        console.print(f"[yellow]{diff['stopped']}[/]")
