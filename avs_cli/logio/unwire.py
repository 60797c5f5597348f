"""Messages decoded straight from their bytes (ROS 2 CDR and ROS 1): the reading counterpart of
:mod:`.wire`, giving the very objects the type store's deserialiser gives, several times faster.

The type store's generated deserialiser walks a message field by field, in Python: tens of
microseconds per message, most of a log read's decoding time. But the messages on one topic of
a log share their *layout* (string lengths and contents, sequence counts, hence every offset):
only the numbers change. So a :class:`MessageDecoder` parses the first message of a layout
against its definition in the type store, exactly as the deserialiser would (CDR alignment from
the start of the payload, string and sequence lengths as the message holds them, bounds and
string terminators checked), and compiles what it found into a *plan*: one ``struct`` that
unpacks every length, string and scalar at its offset, the values the layout depends on, and
the expression that builds the message object from the unpacked values and ``np.frombuffer``
views at the arrays' offsets. A later message is decoded by the plan only if it has the same
size and the same values at every layout-deciding place (so a parse of it would reach the same
offsets); otherwise its own layout is parsed and compiled. A message the parser refuses (a
big-endian CDR message, one that runs past its end, a type with fields the compiler does not
handle) goes to the type store's deserialiser, which decodes it or raises what it always raised.

The objects are the type store's own message classes, with the same values, array dtypes and
shapes (arrays read-only views on the bytes, as the deserialiser makes them); the tests compare
both decoders on every message of real logs in every format and on random messages.
"""

from __future__ import annotations

import operator
import struct
from collections.abc import Callable
from typing import Any, Final

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys.store import Typestore

#: struct codes and sizes [bytes] of the primitives, as the type store's deserialisers read
#: them (rosbags' ``byte`` is signed, ``char`` unsigned).
_PRIMITIVES: Final[dict[str, tuple[str, int]]] = {
    "bool": ("?", 1),
    "byte": ("b", 1),
    "char": ("B", 1),
    "int8": ("b", 1),
    "uint8": ("B", 1),
    "int16": ("h", 2),
    "uint16": ("H", 2),
    "int32": ("i", 4),
    "uint32": ("I", 4),
    "int64": ("q", 8),
    "uint64": ("Q", 8),
    "float32": ("f", 4),
    "float64": ("d", 8),
}
#: numpy dtypes of primitive arrays, as the type store's deserialisers make them.
_DTYPES: Final[dict[str, type]] = {
    "bool": np.bool_,
    "byte": np.byte,
    "char": np.uint8,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
    "float32": np.float32,
    "float64": np.float64,
}
#: The CDR encapsulation header the plans decode: plain CDR, little endian (options ignored).
_CDR_LITTLE_ENDIAN: Final = b"\x00\x01"
_CDR_HEADER_BYTES: Final = 4
#: CDR: the deserialiser accepts up to this many bytes after the message (padding).
_CDR_TRAILING_MAX: Final = 3
_COUNT: Final = struct.Struct("<I")
#: The placeholder field rosbags gives a message without fields (ROS 1 writes nothing for it).
_EMPTY_MEMBER: Final = "structure_needs_at_least_one_member"
#: Plans kept per message type (one per layout in use: a topic has one to a few, e.g. a
#: ServoStep per skip reason; a few logs read in turn by one process, a few more).
_PLANS_KEPT: Final = 8
#: Layouts a decoder compiles freely; beyond them it compiles a new one only while its plans
#: have decoded at least _HITS_PER_COMPILE messages per layout compiled (a compile costs about
#: what a plan saves over ten messages), so a source whose every message has its own layout (a
#: foreign log) ends up with the type store's deserialiser instead of compiling for each.
_COMPILES_FREE: Final = 64
_HITS_PER_COMPILE: Final = 16
#: Values (lengths, strings, scalars) a plan may unpack: a message with more (a sequence of
#: thousands of strings or messages) is left to the type store rather than compiled into one
#: huge function.
_VALUES_MAX: Final = 4096

#: A plan: the message object, or None if the bytes have another layout than the plan's.
Plan = Callable[[bytes | memoryview], Any]
#: The type store's deserialiser for one serialisation: (bytes, type name) -> message object.
Fallback = Callable[[bytes | memoryview, str], Any]


class _Unfit(Exception):
    """The message cannot be compiled into a plan (the type store's deserialiser decides)."""


class _Compiler:
    """Parses one message against its definition and compiles a :data:`Plan` for its layout."""

    def __init__(self, store: Typestore, data: bytes | memoryview, *, ros1: bool) -> None:
        self._store = store
        self._data = data
        self._ros1 = ros1
        self._size = len(data)
        self._base = 0 if ros1 else _CDR_HEADER_BYTES  # CDR aligns from the payload's start
        self._pos = self._base
        self._format = ["<"]
        self._covered = 0  # bytes the struct format covers so far
        self._values = 0  # values the struct unpacks so far
        self._checks: list[tuple[int, object]] = []  # (value index, the layout's value)
        self._names: dict[str, object] = {"fb": np.frombuffer}

    # -- the struct that unpacks lengths, strings and scalars --------------------------------

    def _item(self, code: str, size: int) -> str:
        """Unpack ``code`` (``size`` bytes) at the current position; the expression of its value."""
        if self._pos + size > self._size:
            raise _Unfit("the message ends early")
        if self._values >= _VALUES_MAX:
            raise _Unfit("too many values for a plan")
        if self._pos > self._covered:
            self._format.append(f"{self._pos - self._covered}x")
        self._format.append(code)
        self._covered = self._pos + size
        self._pos += size
        self._values += 1
        return f"v[{self._values - 1}]"

    def _checked(self, code: str, size: int, value: object) -> None:
        self._item(code, size)
        self._checks.append((self._values - 1, value))

    def _name(self, prefix: str, value: object) -> str:
        name = f"{prefix}{len(self._names)}"
        self._names[name] = value
        return name

    def _align(self, size: int) -> None:
        if not self._ros1:
            self._pos += -(self._pos - self._base) % size

    # -- fields ------------------------------------------------------------------------------

    def _count(self) -> int:
        """A uint32 length or count: part of the layout."""
        self._align(4)
        if self._pos + 4 > self._size:
            raise _Unfit("the message ends early")
        (count,) = _COUNT.unpack_from(self._data, self._pos)
        self._checked("I", 4, count)
        return int(count)

    def _string(self) -> str:
        """A string: its length and bytes are part of the layout, so its text is a constant."""
        length = self._count()
        if self._pos + length > self._size:
            raise _Unfit("a string runs past the message's end")
        raw = bytes(self._data[self._pos : self._pos + length])
        if not self._ros1 and (length < 1 or raw[-1] != 0):
            raise _Unfit("a CDR string without its terminator")
        text = (raw if self._ros1 else raw[:-1]).decode()
        if length:
            self._checked(f"{length}s", length, raw)
        return self._name("K", text)

    def _primitive(self, basetype: str) -> str:
        code, size = _PRIMITIVES[basetype]
        self._align(size)
        return self._item(code, size)

    def _array(self, basetype: str, count: int) -> str:
        """``count`` primitives as an ``np.frombuffer`` view at their offset."""
        _, size = _PRIMITIVES[basetype]
        if count:
            self._align(size)
        offset = self._pos
        if offset + count * size > self._size:
            raise _Unfit("an array runs past the message's end")
        self._pos += count * size
        return f"fb(data, {self._name('D', _DTYPES[basetype])}, {count}, {offset})"

    def _field(self, desc: Any) -> str:
        kind = desc[0]
        if kind == Nodetype.NAME:
            return self.message(desc[1])
        if kind == Nodetype.BASE:
            basetype, bound = desc[1]
            if bound:
                raise _Unfit("bounded strings are left to the type store")
            return self._string() if basetype == "string" else self._primitive(basetype)
        if kind == Nodetype.ARRAY:
            subdesc, count = desc[1]
            return self._items(subdesc, count)
        if kind == Nodetype.SEQUENCE:
            subdesc, bound = desc[1]
            if bound:
                raise _Unfit("bounded sequences are left to the type store")
            count = self._count()
            if count > self._store.max_sequence_length:
                raise _Unfit("a sequence longer than the type store allows")
            return self._items(subdesc, count)
        raise _Unfit(f"field kind {kind}")

    def _items(self, subdesc: Any, count: int) -> str:
        """A fixed array or a sequence: primitives as one view, strings and messages as a list."""
        if subdesc[0] == Nodetype.BASE and subdesc[1][0] != "string":
            if subdesc[1][0] not in _PRIMITIVES:
                raise _Unfit(f"primitive {subdesc[1][0]}")
            return self._array(subdesc[1][0], count)
        if subdesc[0] not in (Nodetype.BASE, Nodetype.NAME):
            raise _Unfit("nested arrays")
        if count > _VALUES_MAX:  # (a message of no bytes would not stop the loop below early)
            raise _Unfit("too many items for a plan")
        items = [self._field(subdesc) for _ in range(count)]
        return f"[{', '.join(items)}]"

    def message(self, typename: str) -> str:
        """The expression that builds a ``typename`` object from the values (``v``, ``data``)."""
        if typename not in self._store.fielddefs:
            raise _Unfit(f"{typename} is not in the type store")
        _, fields = self._store.fielddefs[typename]
        arguments = []
        for name, desc in fields:
            if self._ros1 and name == _EMPTY_MEMBER:
                continue
            if desc[0] == Nodetype.BASE and desc[1][0] not in _PRIMITIVES and desc[1][0] != "string":
                raise _Unfit(f"primitive {desc[1][0]}")
            arguments.append(self._field(desc))
        cls = self._name("C", self._store.types[typename])
        return f"{cls}({', '.join(arguments)})"

    def compile(self, typename: str) -> Plan:
        """The plan of this message's layout (_Unfit if the message doesn't parse)."""
        if not self._ros1:
            if bytes(self._data[:2]) != _CDR_LITTLE_ENDIAN or self._size < _CDR_HEADER_BYTES:
                raise _Unfit("not little-endian plain CDR")
            self._pos = 0
            self._checked("2s", 2, _CDR_LITTLE_ENDIAN)
            self._pos = self._base
        built = self.message(typename)
        if self._ros1 and self._pos != self._size:
            raise _Unfit("bytes after the message")
        if not self._ros1 and self._pos + _CDR_TRAILING_MAX < self._size:
            raise _Unfit("bytes after the message")
        indices = [index for index, _ in self._checks]
        expected = [value for _, value in self._checks]
        self._names["S"] = struct.Struct("".join(self._format)).unpack_from
        self._names["L"] = self._size
        check = ""
        if indices:  # a ROS 1 message without strings or sequences has a fixed layout
            self._names["G"] = operator.itemgetter(*indices)
            self._names["E"] = expected[0] if len(expected) == 1 else tuple(expected)
            check = "    if G(v) != E:\n        return None\n"
        # Only generated names and integers go into the source; every value is in the namespace.
        source = (
            "def plan(data):\n"
            "    if len(data) != L:\n"
            "        return None\n"
            "    v = S(data)\n"
            f"{check}"
            f"    return {built}\n"
        )
        namespace: dict[str, Any] = dict(self._names)
        exec(compile(source, f"<plan {typename}>", "exec"), namespace)  # noqa: S102 - generated above
        plan: Plan = namespace["plan"]
        return plan


def compile_plan(store: Typestore, data: bytes | memoryview, typename: str, *, ros1: bool) -> Plan | None:
    """The plan of ``data``'s layout as a ``typename`` (CDR, or ROS 1 with ``ros1``), or None if
    the parser refuses the message (then only the type store's deserialiser can judge it)."""
    try:
        return _Compiler(store, data, ros1=ros1).compile(typename)
    except (_Unfit, struct.error, UnicodeDecodeError, ValueError, KeyError, IndexError):
        return None


class MessageDecoder:
    """Decodes the messages of one log (one type store, one serialisation) by compiled plans,
    falling back to ``fallback`` (the type store's deserialiser) for what no plan fits."""

    def __init__(self, store: Typestore, fallback: Fallback, *, ros1: bool = False) -> None:
        self._store = store
        self._fallback = fallback
        self._ros1 = ros1
        self._plans: dict[str, list[Plan]] = {}
        self._compiles = 0
        self._hits = 0
        #: messages the fallback decoded (for the tests and the benchmark)
        self.fallbacks = 0

    def __call__(self, data: bytes | memoryview, typename: str) -> Any:
        plans = self._plans.get(typename)
        if plans is not None:
            for index, plan in enumerate(plans):
                message = plan(data)
                if message is not None:
                    self._hits += 1
                    if index:  # the layout in use first next time
                        plans.insert(0, plans.pop(index))
                    return message
        return self._new_layout(data, typename)

    def _new_layout(self, data: bytes | memoryview, typename: str) -> Any:
        plan = None
        if self._compiles < _COMPILES_FREE or self._hits >= _HITS_PER_COMPILE * self._compiles:
            self._compiles += 1
            plan = compile_plan(self._store, data, typename, ros1=self._ros1)
        message = None
        if plan is not None:
            try:
                message = plan(data)
            except (ValueError, TypeError):
                message = None
        if message is None:
            self.fallbacks += 1
            return self._fallback(data, typename)
        assert plan is not None
        plans = self._plans.setdefault(typename, [])
        plans.insert(0, plan)
        del plans[_PLANS_KEPT:]
        return message
