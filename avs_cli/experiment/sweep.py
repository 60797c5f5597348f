"""Sweep files and batch targets: what ``avs batch`` runs, expanded into validated run specs.

A sweep file is a YAML mapping with a ``sweep:`` name::

    sweep: gains                               # the sweep's name (marks the file as a sweep)
    description: translation gain against seeds
    base: ../hosoda1998.yaml                   # or a list; paths relative to this file
    set: {duration_s: 20}                      # overrides for every run (or a list of K=V)
    variants:                                  # labelled override sets (like avs compare --gains)
      - {label: eq5, set: {controller.law: eq5}}
      - {label: eq14, set: {controller.law: eq14},
         expect: ["mean(all.peak_point_error_px) < 9 px"]}   # this variant's own, as the sweep's
    grid:                                      # the product over --set paths
      controller.K_a[0]: [0.01, 0.03]          # (block style: YAML's {...} does not allow [ ] in keys)
    zip:                                       # paired lists, one run per position
      controller.rate_limit: [0.2, 0.3]
      controller.null_damping: [4, 6]
    seeds: 3                                   # 0, 1, 2; or a list [0, 7]
    expect:                                    # per run, and aggregates over the seeds
      - verdict in [tracked, sluggish]
      - max(all.peak_point_error_px) < 10 px

Runs are the product base × variants × grid × zip × seeds, in that order (the order is the
run index, so run ids are stable while the file is). A *parameter set* is one run without its
seed: aggregate expectations (``mean(...)``, ``max(...)``, ...) are judged over its seeds. A
variant's own ``expect:`` lines (per run and aggregates) apply to its parameter sets only, beside
the sweep's (a variant's ``set: {expect: [...]}`` replaces the scenario's block instead, and
takes no aggregates).

A folder target means every ``*.yaml`` under it: a mapping with ``sweep:`` is a sweep, one with
``controller:`` a scenario (one run, its own ``expect:``); anything else (gain files, notes) is
skipped and listed as such. Everything is expanded and validated (each run's scenario, each
expectation's metric names and units) before any run starts: bad input is one ScenarioError.
"""

from __future__ import annotations

import fnmatch
import hashlib
import itertools
import json
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from avs_cli.errors import ScenarioError
from avs_cli.experiment import expect
from avs_cli.experiment.scenario import apply_override, load_raw, scenario_from_mapping

SWEEP_KEYS = ("sweep", "description", "base", "set", "variants", "grid", "zip", "seeds", "expect")
#: the most runs one batch may expand to (refused above it, saying the count)
MAX_RUNS = 100_000
#: the most seeds a sweep may name by count
MAX_SEEDS = 10_000
_SAFE = re.compile(r"[^A-Za-z0-9_.=-]+")


@dataclass(frozen=True)
class PlannedRun:
    """One run of a batch, validated: its id, where it came from and its scenario mapping."""

    run_id: str
    group: str                     # the parameter set (the run without its seed)
    source: str                    # file (sweep or scenario) it came from
    base: str                      # the scenario file
    label: str                     # the variant/grid/zip part, human-readable ('' for none)
    overrides: tuple[str, ...]     # every --set applied to the base, in order
    seed: int
    scenario: dict                 # the raw mapping with the overrides applied
    spec_hash: str                 # of the scenario mapping: a resumed batch reruns what changed
    params: tuple[tuple[str, Any], ...] = ()  # the swept values (grid/zip keys → value)
    expectations: tuple[expect.Expectation, ...] = ()   # per-run (the scenario's and the sweep's)


@dataclass(frozen=True)
class Target:
    """One sweep or scenario file with its runs and its aggregate expectations."""

    path: Path
    name: str
    kind: str                      # "sweep" | "scenario"
    runs: tuple[PlannedRun, ...]
    #: parameter set (group) → its aggregate expectations (the sweep's and its variant's)
    aggregates: dict[str, tuple[expect.Expectation, ...]] = field(default_factory=dict)
    swept: tuple[str, ...] = ()    # grid/zip keys, for the figures
    zipped: tuple[str, ...] = ()   # the zip keys among them (paired: they move together)
    keys: dict[str, expect.PhaseKeys] = field(default_factory=dict)  # group → phase keys


@dataclass(frozen=True)
class Plan:
    targets: tuple[Target, ...]
    skipped: tuple[str, ...]       # YAML files that were neither a sweep nor a scenario

    @property
    def runs(self) -> list[PlannedRun]:
        return [r for t in self.targets for r in t.runs]


def _as_assignments(value: Any, where: str) -> list[str]:
    """``set:`` as a mapping {path: value} or a list of 'path=value' lines."""
    if value is None:
        return []
    if isinstance(value, dict):
        return [f"{k}={json.dumps(v)}" for k, v in value.items()]
    if isinstance(value, list) and all(isinstance(v, str) for v in value):
        return list(value)
    raise ScenarioError(f"{where}: must be a mapping of key paths to values or a list of KEY=VALUE")


def _axis_lists(value: Any, where: str, same_length: bool) -> list[tuple[str, list[Any]]]:
    if value is None:
        return []
    if not isinstance(value, dict) or not value:
        raise ScenarioError(f"{where}: must map key paths to lists of values")
    axes = []
    for k, v in value.items():
        if not isinstance(v, list) or not v:
            raise ScenarioError(f"{where}.{k}: must be a non-empty list of values")
        axes.append((str(k), v))
    if same_length and len({len(v) for _, v in axes}) > 1:
        raise ScenarioError(f"{where}: paired lists must have the same length, got "
                            + ", ".join(f"{k}: {len(v)}" for k, v in axes))
    return axes


def _seeds(value: Any, where: str) -> list[int] | None:
    if value is None:
        return None
    if isinstance(value, bool):
        raise ScenarioError(f"{where}: a count or a list of seeds")
    if isinstance(value, int):
        if not 1 <= value <= MAX_SEEDS:
            raise ScenarioError(f"{where}: a count from 1 to {MAX_SEEDS}, got {value}")
        return list(range(value))
    if isinstance(value, list) and value and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0
                                                for s in value):
        if len(set(value)) != len(value):
            raise ScenarioError(f"{where}: seeds repeat")
        return list(value)
    raise ScenarioError(f"{where}: a count or a list of seeds (integers >= 0)")


def _short(key: str) -> str:
    return key.split(".")[-1]


def _slug(text: str) -> str:
    return _SAFE.sub("_", text).strip("_")[:80]


def _variants(raw: Any, where: str) -> list[tuple[str, list[str], list[str]]]:
    """(label, assignments, expect lines) per variant."""
    if raw is None:
        return [("", [], [])]
    if not isinstance(raw, list) or not raw:
        raise ScenarioError(f"{where}: a list of {{label: ..., set: {{...}}}}")
    out = []
    for i, v in enumerate(raw):
        if not isinstance(v, dict) or "label" not in v or set(v) - {"label", "set", "expect"}:
            raise ScenarioError(f"{where}[{i}]: each variant is {{label: TEXT, set: {{key.path: value}}, "
                                "expect: [lines] (optional)}")
        lines = v.get("expect") or []
        if not isinstance(lines, list) or not all(isinstance(x, str) for x in lines):
            raise ScenarioError(f"{where}[{i}].expect: a list of expectation lines")
        out.append((str(v["label"]), _as_assignments(v.get("set"), f"{where}[{i}].set"), lines))
    labels = [label for label, _, _ in out]
    if len(set(labels)) != len(labels):
        raise ScenarioError(f"{where}: variant labels must be unique, got {labels}")
    return out


def _spec_hash(mapping: dict) -> str:
    return hashlib.sha256(json.dumps(mapping, sort_keys=True).encode()).hexdigest()[:16]


def _plan_run(index: int, base_path: Path, base_raw: dict, assignments: Sequence[str], seed: int | None,
              label: str, source: str, group: str, params: tuple, extra_expect: Sequence[str],
              allow_aggregates: bool) -> tuple[PlannedRun, expect.PhaseKeys, list[expect.Expectation]]:
    mapping = json.loads(json.dumps(base_raw))  # a deep copy of plain YAML data
    where = f"{source} [{label or base_path.name}{'' if seed is None else f' seed={seed}'}]"
    for a in assignments:
        try:
            apply_override(mapping, a)
        except ScenarioError as exc:
            raise ScenarioError(f"{source}: {exc}") from None
    overrides = list(assignments)
    if seed is not None:
        mapping["seed"] = seed
        overrides.append(f"seed={seed}")
    scenario = scenario_from_mapping(mapping, where)
    lines, keys = expect.for_scenario(scenario, where, extra=extra_expect, allow_aggregates=allow_aggregates)
    per_run = tuple(e for e in lines if not e.is_aggregate)
    aggs = [e for e in lines if e.is_aggregate]
    name = "-".join(p for p in (f"{index:04d}", _slug(base_path.stem), _slug(label),
                                "" if seed is None else f"s{seed}") if p)
    run = PlannedRun(run_id=name, group=group, source=source, base=str(base_path), label=label,
                     overrides=tuple(overrides), seed=scenario.seed, scenario=mapping,
                     spec_hash=_spec_hash(mapping), params=params, expectations=per_run)
    return run, keys, aggs


def load_sweep(path: Path, start_index: int = 0) -> Target:
    """A sweep file → its validated runs (ScenarioError on any bad part)."""
    raw = load_raw(path)
    where = str(path)
    unknown = sorted(set(raw) - set(SWEEP_KEYS))
    if unknown:
        raise ScenarioError(f"{where}: unknown key(s) {unknown}; a sweep file has {list(SWEEP_KEYS)}")
    name = raw.get("sweep")
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_.-]{1,100}", name) or name in (".", ".."):
        raise ScenarioError(f"{where}: sweep: must be a name (letters, digits, _.-)")
    bases = raw.get("base")
    bases = [bases] if isinstance(bases, str) else bases
    if not isinstance(bases, list) or not bases or not all(isinstance(b, str) for b in bases):
        raise ScenarioError(f"{where}: base: must name one scenario file or a list of them "
                            "(relative to the sweep file)")
    common = _as_assignments(raw.get("set"), f"{where}: set")
    variants = _variants(raw.get("variants"), f"{where}: variants")
    grid = _axis_lists(raw.get("grid"), f"{where}: grid", same_length=False)
    zipped = _axis_lists(raw.get("zip"), f"{where}: zip", same_length=True)
    seeds = _seeds(raw.get("seeds"), f"{where}: seeds")
    extra = raw.get("expect") or []
    if not isinstance(extra, list):
        raise ScenarioError(f"{where}: expect must be a list of lines")
    grid_combos = list(itertools.product(*(v for _, v in grid))) if grid else [()]
    zip_rows = list(zip(*(v for _, v in zipped))) if zipped else [()]
    total = len(bases) * len(variants) * len(grid_combos) * len(zip_rows) * len(seeds or [None])
    if total > MAX_RUNS:
        raise ScenarioError(f"{where}: expands to {total} runs; the limit is {MAX_RUNS}")
    runs: list[PlannedRun] = []
    keys: dict[str, expect.PhaseKeys] = {}
    aggregates: dict[str, tuple[expect.Expectation, ...]] = {}
    index = start_index
    for b in bases:
        base_path = (path.parent / b)
        base_raw = load_raw(base_path)
        for (vlabel, vset, vexpect), combo, row in itertools.product(variants, grid_combos, zip_rows):
            params = tuple((k, v) for (k, _), v in zip(grid, combo)) + tuple((k, v) for (k, _), v in zip(zipped, row))
            assignments = [*common, *vset] + [f"{k}={json.dumps(v)}" for k, v in params]
            label = " ".join(p for p in [vlabel] + [f"{_short(k)}={json.dumps(v)}" for k, v in params] if p)
            group = f"{name}/{Path(b).stem}" + (f" [{label}]" if label else "")
            for seed in seeds or [None]:
                run, k, aggs = _plan_run(index, base_path, base_raw, assignments, seed, label, where, group,
                                         params, [*extra, *vexpect], allow_aggregates=True)
                runs.append(run)
                keys[group] = k
                aggregates[group] = tuple(aggs)
                index += 1
    swept = tuple(k for k, _ in grid) + tuple(k for k, _ in zipped)
    return Target(path=path, name=name, kind="sweep", runs=tuple(runs), aggregates=aggregates,
                  swept=swept, zipped=tuple(k for k, _ in zipped), keys=keys)


def load_single(path: Path, start_index: int = 0, overrides: Sequence[str] = ()) -> Target:
    """A scenario file as a one-run target (its own ``expect:``)."""
    raw = load_raw(path)
    run, keys, _ = _plan_run(start_index, path, raw, list(overrides), None, "", str(path), str(path), (), (),
                             allow_aggregates=False)
    return Target(path=path, name=path.stem, kind="scenario", runs=(run,), keys={run.group: keys})


def classify(path: Path) -> str | None:
    """'sweep', 'scenario' or None (neither) for one YAML file, by its top-level keys."""
    raw = load_raw(path)
    if "sweep" in raw:
        return "sweep"
    if "controller" in raw:
        return "scenario"
    return None


def excluded_by(path: Path, pattern: str) -> bool:
    """``--exclude PATTERN``: a glob (``fnmatch``) on the file's path as listed, e.g.
    ``scenarios/study/*.yaml``, or a folder (with or without a trailing ``/``) that holds it."""
    text = path.as_posix()
    folder = pattern.rstrip("/")
    return fnmatch.fnmatchcase(text, pattern) or (bool(folder) and text.startswith(folder + "/"))


def plan(targets: Sequence[Path], exclude: Sequence[str] = ()) -> Plan:
    """Expand the command line's targets (files or folders) into a validated plan, leaving out
    the files an ``exclude`` pattern names (:func:`excluded_by`; a pattern that names no file
    is a ScenarioError: it is a typo, or the plan is not what its author thinks)."""
    if not targets:
        raise ScenarioError("give a scenario, a sweep file or a folder of them, e.g. avs batch scenarios/")
    listed: list[Path] = []
    for t in targets:
        t = Path(t)
        if t.is_dir():
            listed += sorted(p for p in t.rglob("*.yaml") if p.is_file())
        elif t.exists():
            listed.append(t)
        else:
            raise ScenarioError(f"{t}: no such file or folder")
    for pattern in exclude:
        if not any(excluded_by(f, pattern) for f in listed):
            raise ScenarioError(f"--exclude {pattern}: matches none of the {len(listed)} files listed "
                                f"(a glob on their paths as listed, e.g. {listed[0].parent.as_posix()}/*.yaml, "
                                "or a folder)")
    files = [f for f in listed if not any(excluded_by(f, pattern) for pattern in exclude)]
    seen: set[Path] = set()
    out: list[Target] = []
    skipped: list[str] = []
    index = 0
    for f in files:
        real = f.resolve()
        if real in seen:
            continue
        seen.add(real)
        kind = classify(f)
        if kind is None:
            skipped.append(str(f))
            continue
        target = load_sweep(f, index) if kind == "sweep" else load_single(f, index)
        index += len(target.runs)
        out.append(target)
    if not out:
        raise ScenarioError(f"no scenario or sweep file in {', '.join(str(t) for t in targets)}"
                            + (f" once {len(listed) - len(files)} excluded" if exclude else "")
                            + (f" (skipped {len(skipped)} other YAML files)" if skipped else ""))
    return Plan(tuple(out), tuple(skipped))
