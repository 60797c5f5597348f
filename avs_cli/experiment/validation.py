"""Reading YAML strictly and saying what is wrong in the scenario's own words.

- :func:`load_yaml`: YAML with duplicate keys refused (with the line), nesting deeper than
  ``MAX_NESTING_DEPTH`` refused before the parser recurses, and at most ``MAX_YAML_VALUES``
  values after anchors are expanded (so an alias bomb cannot hang validation).
- :func:`format_errors`: one line from a pydantic ``ValidationError``: unknown keys first
  (with a "did you mean"), then the first other problem, phrased as a sentence about the field
  (never pydantic's type names such as ``list[float]`` or ``literal[...]``), blamed on the
  ``--set`` that put the value there when one did.
"""

from __future__ import annotations

import difflib
import math
import re
import types
import typing
from collections.abc import Sequence
from typing import Any, Union

import yaml
from pydantic import BaseModel, ValidationError

from avs_cli.experiment.limits import MAX_NESTING_DEPTH, MAX_YAML_VALUES

Loc = tuple[str | int, ...]


class YamlProblem(ValueError):
    """The text is YAML the scenario loader refuses (duplicate key, too deep, too large)."""


class _StrictLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate mapping keys and too-deep nesting."""

    _depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        self._depth += 1
        try:
            if self._depth > MAX_NESTING_DEPTH:
                mark = self.peek_event().start_mark
                raise YamlProblem(f"nested deeper than {MAX_NESTING_DEPTH} levels at line {mark.line + 1}")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if not isinstance(key_node, yaml.ScalarNode):
                    continue
                key = self.construct_object(key_node, deep=deep)
                line = key_node.start_mark.line + 1
                if key in seen:
                    raise YamlProblem(f"duplicate key {key!r} at line {line} (first at line {seen[key]})")
                seen[key] = line
        return super().construct_mapping(node, deep=deep)


def _count_values(data: Any) -> None:
    """Refuse more than MAX_YAML_VALUES values in total (anchors count every time they are used)."""
    stack, count = [data], 0
    while stack:
        item = stack.pop()
        count += 1
        if count > MAX_YAML_VALUES:
            raise YamlProblem(f"more than {MAX_YAML_VALUES} values (after expanding anchors)")
        if isinstance(item, dict):
            stack.extend(item.values())
        elif isinstance(item, list):
            stack.extend(item)


def load_yaml(text: str) -> Any:
    """``yaml.safe_load`` with the checks above; raises ``YamlProblem`` or ``yaml.YAMLError``."""
    loader = _StrictLoader(text)
    try:
        data = loader.get_single_data()
    finally:
        loader.dispose()
    _count_values(data)
    return data


def yaml_problem(exc: Exception) -> str:
    """A YAML failure as a phrase: 'not valid YAML at line 3', 'duplicate key ...'."""
    if isinstance(exc, YamlProblem):
        return str(exc)
    mark = getattr(exc, "problem_mark", None)
    return "not valid YAML" + (f" at line {mark.line + 1}" if mark else "")


# ---- pydantic errors in plain words -----------------------------------------------------

_IDENT = re.compile(r"^[A-Za-z_]\w*$")
_TYPE_TAGS = {"float", "int", "str", "bool", "list", "dict", "tuple", "none", "set"}
#: what a union-typed field accepts, by field name
UNION_FIELDS = {
    "K_a": "must be a number, a list of 4 numbers or a 4x4 matrix",
    "K_x": "must be a number, a list of m numbers or an m x m matrix (m = 2 x tracker.n_markers)",
    "rho_a": "must be a number or a list of 4 numbers",
    "rho_x": "must be a number or a list of m numbers (m = 2 x tracker.n_markers)",
    "k_r": "must be a list of numbers, one per controlled joint, or null",
    "axis": "must be one of right, left, up, down, away, toward, optical, or a vector [x, y, z]",
}
#: error types that say the value had the right type but a wrong value (preferred in a union)
_VALUE_ERRORS = {
    "finite_number", "greater_than", "greater_than_equal", "less_than", "less_than_equal",
    "value_error", "too_long", "too_short",
}
_BOUND_WORDS = {
    "greater_than": ("gt", ">"), "greater_than_equal": ("ge", ">="),
    "less_than": ("lt", "<"), "less_than_equal": ("le", "<="),
}


def _is_tag(part: Any) -> bool:
    return isinstance(part, str) and (not _IDENT.match(part) or part in _TYPE_TAGS)


def field_loc(loc: Loc) -> Loc:
    """The scenario keys of a pydantic location, type tags (``list[float]``, ...) dropped."""
    return tuple(p for p in loc if not _is_tag(p))


def dotted(loc: Loc) -> str:
    """('target', 'motions', 0, 'amount') -> 'target.motions[0].amount'."""
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _shown(value: Any) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _keys_at(model: type[BaseModel], loc: Loc) -> list[str]:
    """Field names (and aliases) of the model found at ``loc`` inside ``model`` ([] if none)."""
    current: Any = model
    for part in loc:
        if isinstance(part, int):
            continue
        if not (isinstance(current, type) and issubclass(current, BaseModel)):
            return []
        fields = current.model_fields
        name = next((n for n, f in fields.items() if part in (n, f.alias)), None)
        if name is None:
            return []
        current = _model_in(fields[name].annotation)
    if isinstance(current, type) and issubclass(current, BaseModel):
        return [f.alias or n for n, f in current.model_fields.items()]
    return []


def _model_in(annotation: Any) -> Any:
    """The pydantic model inside ``list[M]``, ``M | None``, ... (or None)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    origin = typing.get_origin(annotation)
    if origin in (list, tuple, Union, types.UnionType, dict):
        for arg in typing.get_args(annotation):
            found = _model_in(arg)
            if found is not None:
                return found
    return None


def _sentence(err: dict[str, Any], where: Loc, model: type[BaseModel]) -> str:
    kind, ctx, value = err["type"], err.get("ctx") or {}, err.get("input")
    if kind == "extra_forbidden":
        parent, key = where[:-1], where[-1] if where else ""
        match = difflib.get_close_matches(str(key), _keys_at(model, parent), n=1, cutoff=0.6)
        return "unknown key" + (f" (did you mean {match[0]}?)" if match else
                                " (check the spelling; see the README's scenario reference)")
    if kind == "missing":
        return "required field is missing"
    if kind == "finite_number":
        return f"must be a finite number, got {_shown(value)} (NaN and infinity are refused)"
    if kind in _BOUND_WORDS:
        key, word = _BOUND_WORDS[kind]
        return f"must be {word} {ctx.get(key)}, got {_shown(value)}"
    if kind in ("float_parsing", "float_type", "int_from_float") or kind.startswith("decimal"):
        return f"must be a number, got {_shown(value)}" if kind != "int_from_float" else \
            f"must be a whole number, got {_shown(value)}"
    if kind in ("int_parsing", "int_type", "int_parsing_size"):
        return f"must be a whole number, got {_shown(value)}"
    if kind in ("bool_parsing", "bool_type"):
        return f"must be true or false, got {_shown(value)}"
    if kind in ("string_type", "string_sub_type"):
        return f"must be text, got {_shown(value)}"
    if kind == "string_too_long":
        return f"must be at most {ctx.get('max_length')} characters, got {len(str(value))}"
    if kind == "string_pattern_mismatch":
        return f"may contain only letters, digits and _ . -, got {_shown(value)}"
    if kind in ("list_type", "tuple_type", "set_type"):
        return f"must be a list, got {_shown(value)}"
    if kind in ("dict_type", "model_type", "model_attributes_type"):
        return f"must be a mapping, got {_shown(value)}"
    if kind == "literal_error":
        choices = re.findall(r"'([^']*)'", str(ctx.get("expected", "")))
        return f"must be one of {', '.join(choices)}, got {_shown(value)}"
    if kind == "too_long":
        return f"must have at most {ctx.get('max_length')} items, got {ctx.get('actual_length')}"
    if kind == "too_short":
        return f"must have at least {ctx.get('min_length')} items, got {ctx.get('actual_length')}"
    msg = str(err["msg"]).removeprefix("Value error, ")
    return msg.replace("Input should be", "must be")


def _override_paths(overrides: Sequence[str]) -> list[tuple[str, Loc]]:
    """Each ``--set KEY=VALUE``'s KEY and its location tuple."""
    out = []
    for assignment in overrides:
        key = assignment.split("=", 1)[0].strip()
        loc: list[str | int] = []
        for part in key.split("."):
            loc.append(part.split("[", 1)[0])
            loc.extend(int(i) for i in re.findall(r"\[(\d+)\]", part))
        out.append((key, tuple(loc)))
    return out


def _blame(where: Loc, overrides: Sequence[str]) -> str | None:
    """The last ``--set`` KEY that set ``where`` (or a mapping around it, or a part of it)."""
    for key, loc in reversed(_override_paths(overrides)):
        n = min(len(loc), len(where))
        if loc[:n] == where[:n] and n:
            return key
    return None


_PREFIX = re.compile(r"^([A-Za-z_][\w.\[\]]*): ")


def _field_key(loc: Loc) -> Loc:
    """The field a pydantic location belongs to: its parts before the first type tag."""
    for i, part in enumerate(loc):
        if _is_tag(part):
            return tuple(loc[:i])
    return tuple(loc)


def _suggestion(err: dict[str, Any], model: type[BaseModel]) -> Loc | None:
    """For an unknown key: the location of the known key it is probably a typo of."""
    where = field_loc(err["loc"])
    if err["type"] != "extra_forbidden" or not where:
        return None
    match = difflib.get_close_matches(str(where[-1]), _keys_at(model, where[:-1]), n=1, cutoff=0.6)
    return (*where[:-1], match[0]) if match else None


def format_errors(source: str, exc: ValidationError, model: type[BaseModel],
                  overrides: Sequence[str] = ()) -> str:
    """One line: ``SOURCE: FIELD: SENTENCE`` (``--set KEY: ...`` when an override is to blame)."""
    by_field: dict[Loc, list[dict[str, Any]]] = {}
    for err in exc.errors():
        by_field.setdefault(_field_key(err["loc"]), []).append(dict(err))
    # a typo'd key also makes its correct spelling "missing": one problem, reported once
    typo_of = {_suggestion(e, model) for errs in by_field.values() for e in errs} - {None}
    by_field = {loc: errs for loc, errs in by_field.items()
                if not (loc in typo_of and all(e["type"] == "missing" for e in errs))}
    # unknown keys first: a typo'd key otherwise shows up as "required field is missing"
    order = sorted(by_field, key=lambda loc: not any(e["type"] == "extra_forbidden" for e in by_field[loc]))
    key = order[0]
    group = by_field[key]
    union = any(_field_key(e["loc"]) != tuple(e["loc"]) for e in group)
    pick = next((e for e in group if e["type"] == "extra_forbidden"), None) or \
        next((e for e in group if e["type"] in _VALUE_ERRORS), None)
    if pick is None and union and key and str(key[-1]) in UNION_FIELDS:
        where, message = key, UNION_FIELDS[str(key[-1])] + f", got {_shown(group[0].get('input'))}"
    else:
        pick = pick or group[0]
        where = field_loc(pick["loc"])
        message = _sentence(pick, where, model)
    label = dotted(where)
    inner = _PREFIX.match(message) if label else None
    if inner and _IDENT.match(inner.group(1)):  # a model's own check naming one of its fields
        where, message = (*where, inner.group(1)), message[inner.end():]
        label = dotted(where)
    if not label:  # a check across fields: its message starts with the field it names
        match = _PREFIX.match(message)
        label, message = (match.group(1), message[match.end():]) if match else ("", message)
        where = tuple(int(p) if p.isdigit() else p for p in re.split(r"[.\[\]]+", label) if p)
    blamed = _blame(where, overrides)
    if blamed is not None:
        head = f"--set {blamed}: " + (f"{label}: " if label and label != blamed else "")
    else:
        head = f"{source}: " + (f"{label}: " if label else "")
    more = len(by_field) - 1
    return f"{head}{message}" + (f" (and {more} more)" if more > 0 else "")
