"""The reliability corpus (tests/reliability/corpus.py), bigger: counts per category and how
many obeyed the rule (exit code, one ``avs: error:`` line, no traceback, no hang, inputs
unchanged).

    .venv/bin/python benchmarks/reliability_sweep.py [--seed 0] [--scale 4] [--show 5] [--only CATEGORY]

``--scale 1`` is the default test suite's corpus; every case runs in its own temporary folder.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from collections import Counter, defaultdict
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "reliability"))

from corpus import generate, make_logs, run_case  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--scale", type=int, default=4, help="corpus size multiple (1 = the test suite's)")
    parser.add_argument("--show", type=int, default=5, help="failures to print per category")
    parser.add_argument("--only", default=None, help="run only categories containing this text")
    args = parser.parse_args()
    cases = [c for c in generate(args.seed, args.scale) if args.only is None or args.only in c.category]
    tried, passed, exits = Counter(), Counter(), defaultdict(Counter)
    failures = defaultdict(list)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        logs = make_logs(Path(tmp) / "logs") if any(c.needs_logs for c in cases) else {}
        for i, case in enumerate(cases):
            outcome = run_case(case, Path(tmp) / f"case{i:05d}", logs)
            tried[case.category] += 1
            said = "error" if "avs: error:" in outcome.stderr else ("warning" if outcome.stderr else "silent")
            exits[case.category][f"exit {outcome.exit_code} {said}"] += 1
            if outcome.problems:
                failures[case.category].append((case, outcome))
            else:
                passed[case.category] += 1
    elapsed = time.perf_counter() - start
    width = max(len(c) for c in tried) if tried else 10
    print(f"{'category':<{width}}  tried  passed")
    for category in tried:
        print(f"{category:<{width}}  {tried[category]:5d}  {passed[category]:6d}")
    total, ok = sum(tried.values()), sum(passed.values())
    print(f"{'total':<{width}}  {total:5d}  {ok:6d}   ({elapsed:.0f} s, seed {args.seed}, scale {args.scale})")
    for category, counts in exits.items():
        if "corrupt" in category:
            print(f"{category}: " + ", ".join(f"{k}: {v}" for k, v in sorted(counts.items())))
    for items in failures.values():
        for case, outcome in items[: args.show]:
            last = outcome.stderr.splitlines()[-1] if outcome.stderr else ""
            print(f"FAIL {case.id}: {'; '.join(outcome.problems)} | {last[:160]}")


if __name__ == "__main__":
    main()
