"""The import graph is the architecture: logio sees only core.records, errors and the shared
geometry of ours."""

from __future__ import annotations

import subprocess
import sys

ALLOWED = {"avs_cli", "avs_cli.core", "avs_cli.core.records", "avs_cli.errors", "avs_cli.geometry"}


def test_logio_imports_nothing_of_ours_but_core_records_and_errors() -> None:
    script = "import sys, avs_cli.logio; print(*(m for m in sys.modules if m[:7] == 'avs_cli'))"
    listing = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.split()
    ours = {m for m in listing if not m.startswith("avs_cli.logio")}
    assert ours <= ALLOWED
