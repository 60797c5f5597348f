"""``evolve``: :func:`dataclasses.replace` for the frozen states the servo makes every tick.

``replace`` builds the copy through the class's ``__init__``, one field at a time (about 5 µs
for the 12 fields of :class:`~avs_cli.core.step.ServoState`, with a frozen class's
``object.__setattr__`` per field); ``evolve`` copies the instance's attribute dictionary and
sets the changed fields, about 1 µs, the same object otherwise. Only for frozen dataclasses
without ``__post_init__`` or slots (nothing to validate or derive on a copy); the tests check
it against ``replace`` on every class it is used for.
"""

from __future__ import annotations

from typing import Any, TypeVar

T = TypeVar("T")


def evolve(obj: T, **changes: Any) -> T:
    """A copy of the frozen dataclass instance ``obj`` with ``changes`` (field name → value),
    what ``dataclasses.replace(obj, **changes)`` returns."""
    new = object.__new__(type(obj))
    attributes = new.__dict__
    attributes.update(obj.__dict__)
    for name, value in changes.items():
        if name not in attributes:
            raise TypeError(f"{type(obj).__name__} has no field {name!r}")
        attributes[name] = value
    return new
