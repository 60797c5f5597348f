"""What several test modules share: short low-resolution scenarios and the CLI error check.

A plain module (not conftest), so ``from testkit import ...`` means this file whichever
conftest pytest imported first.
"""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "hosoda1998.yaml"

#: 6 s at 160x160: one 0.1 m move right (1-4 s), the paper's numbers otherwise.
SHORT = [
    "duration_s=6.0",
    "camera.width_px=160",
    "camera.height_px=160",
    "tracker.template_px=11",
    "tracker.search_px=6",
    "tracker.min_marker_area_px=4",
    "target.motions=[{kind: translate, axis: right, amount: 0.1, start_s: 1.0, end_s: 4.0}]",
    "expect=[]",  # the paper's checks are about its four motions, not this one
]

#: 2 s at 160x160 (60 ticks): one 0.05 m move right (0.5-1.8 s). For re-run and compare tests.
TINY = [o for o in SHORT if not o.startswith(("duration_s", "target.motions"))] + [
    "duration_s=2.0",
    "target.motions=[{kind: translate, axis: right, amount: 0.05, start_s: 0.5, end_s: 1.8}]",
]


def one_line_error(result) -> str:
    """The CLI's promise for bad input: exit code 2 and one line, no traceback."""
    lines = [line for line in result.output.strip().splitlines() if line.strip()]
    assert result.exit_code == 2, result.output
    assert len(lines) == 1, result.output
    assert "Traceback" not in result.output
    return lines[0]
