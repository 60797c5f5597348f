"""The direct decoders (logio.unwire) give exactly what the rosbags type stores' deserialisers
give: the same message classes, values, array dtypes, shapes and flags, for every message of
real logs in every format and for random messages; a message they cannot parse goes to the
type store, which decodes it or raises what it always raised."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from logio_factories import VARIANTS, build_tick, synthetic_scene, write_every_variant
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore
from test_logio_wire import random_ticks, with_links

from avs_cli.errors import LogError
from avs_cli.logio import reader, unwire, wire
from avs_cli.logio.bag_reader import open_bag
from avs_cli.logio.convert import (
    TOPICS,
    deserialize,
    ros1_typestore,
    serialize_step,
    serialize_tick,
    typestore,
)
from avs_cli.logio.convert import cdr_decoder as cdr_decoder_of_the_process
from avs_cli.logio.frames import read_servo_frames
from avs_cli.logio.msgs import JOINT_STATE_TYPE, SERVO_STEP_TYPE, TF_MESSAGE_TYPE
from avs_cli.logio.records import FaultState, Tick
from avs_cli.logio.unwire import MessageDecoder


def assert_same(got: object, want: object, where: str = "message") -> None:
    """``got`` is ``want``'s equal: same types throughout, arrays with the same dtype, shape,
    writeable flag and values (NaNs equal), lists item by item, messages field by field."""
    assert type(got) is type(want), f"{where}: {type(got)} != {type(want)}"
    if isinstance(want, np.ndarray):
        assert isinstance(got, np.ndarray)
        assert (got.dtype, got.shape) == (want.dtype, want.shape), where
        assert got.flags.writeable == want.flags.writeable, where
        assert np.array_equal(got, want, equal_nan=want.dtype.kind == "f"), where
    elif isinstance(want, list | tuple):
        assert isinstance(got, list | tuple) and len(got) == len(want), where
        for i, (a, b) in enumerate(zip(got, want, strict=True)):
            assert_same(a, b, f"{where}[{i}]")
    elif dataclasses.is_dataclass(want):
        for field in dataclasses.fields(want):
            assert_same(getattr(got, field.name), getattr(want, field.name), f"{where}.{field.name}")
    else:
        assert got == want, f"{where}: {got!r} != {want!r}"


def cdr_decoder() -> MessageDecoder:
    return MessageDecoder(typestore(), typestore().deserialize_cdr)


def ros1_decoder() -> MessageDecoder:
    return MessageDecoder(ros1_typestore(), ros1_typestore().deserialize_ros1, ros1=True)


def ticks_with_everything(count: int = 6) -> list[Tick]:
    """Ticks with arm links on /tf, faults, and skip reasons that change the ServoStep's layout."""
    rng = np.random.default_rng(31)
    ticks = []
    for k in range(count):
        tick = with_links(build_tick(k, rng), rng, 3)
        servo = dataclasses.replace(tick.servo, skip_reason=("", "lost", "stop", "")[k % 4])
        faults = FaultState(step=k, active=("occlusion[0]",) * (k % 2), level=(1.0,) * (k % 2))
        ticks.append(dataclasses.replace(tick, servo=servo, faults=faults))
    return ticks


def every_message(path: Path) -> Iterator[tuple[str, str, bytes | memoryview, MessageDecoder, object]]:
    """(topic, type, bytes, a decoder for the log, the type store's message) of every message."""
    if reader.log_format(path) == "mcap":
        decoder = cdr_decoder()
        with reader._RecordScan(path) as scan:
            for channel, schema_name, message in scan.messages():
                yield channel.topic, schema_name, message.data, decoder, deserialize(message.data, schema_name)
        return
    with open_bag(path) as bag:
        decoder = MessageDecoder(bag.typestore, bag.deserialize, ros1=not bag.is2)
        for connection, _, data in bag.messages():
            yield connection.topic, connection.msgtype, data, decoder, bag.deserialize(data, connection.msgtype)


# -- real logs -----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("unwire")
    ticks = ticks_with_everything()
    return write_every_variant(folder, ticks, synthetic_scene(ticks[0].image.shape))


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_message_of_a_log_decodes_to_the_type_stores_message_without_falling_back(logs, variant) -> None:
    decoders = set()
    topics = set()
    for topic, msgtype, data, decoder, want in every_message(logs[variant]):
        assert_same(decoder(data, msgtype), want, f"{variant} {topic}")
        decoders.add(decoder)
        topics.add(topic)
    (decoder,) = decoders
    assert decoder.fallbacks == 0
    assert {"/camera/image", "/joint_states", "/tf", "/avs/step", "/truth/step", "/faults/active"} <= topics


def read_everything(path: Path) -> tuple[list[Tick], list[reader.RecordedTick], list[object], list[object]]:
    return (
        list(reader.read_ticks(path)),
        list(reader.read_recorded_ticks(path)),
        list(reader.read_steps(path, "/avs/step")),
        list(read_servo_frames(path)),
    )


@pytest.mark.parametrize("variant", VARIANTS)
def test_the_readers_give_the_records_the_type_store_path_gives(logs, variant, monkeypatch) -> None:
    fallbacks = cdr_decoder_of_the_process().fallbacks
    fast = read_everything(logs[variant])
    assert cdr_decoder_of_the_process().fallbacks == fallbacks
    # every message to the type store, whatever plans the decoders hold
    monkeypatch.setattr(MessageDecoder, "__call__", lambda self, data, typename: self._fallback(data, typename))
    slow = read_everything(logs[variant])
    assert len(fast[0]) == len(fast[1]) == len(ticks_with_everything())
    assert [recorded.tick.stamp_ns for recorded in fast[1]] == [tick.stamp_ns for tick in fast[0]]
    assert all(recorded.messages for recorded in fast[1])
    assert_same(fast, slow, variant)


# -- random messages -----------------------------------------------------------------------


def type_store_messages(tick: Tick, scene, dialect: wire.Dialect, seq: int) -> list[tuple[str, str, bytes, object]]:
    store = typestore() if dialect is wire.CDR else ros1_typestore()
    decode = store.deserialize_cdr if dialect is wire.CDR else store.deserialize_ros1
    out = []
    for message in serialize_tick(tick, scene, dialect, seq=seq):
        data = bytes(message.data)
        out.append((message.topic, message.msgtype, data, decode(data, message.msgtype)))
    return out


@settings(max_examples=60, deadline=None)
@given(random_ticks(), random_ticks())
def test_random_ticks_decode_to_the_type_stores_messages_in_cdr_and_ros1(first, second) -> None:
    for dialect, decoder in ((wire.CDR, cdr_decoder()), (wire.ROS1, ros1_decoder())):
        # one decoder for both ticks: the second one's layout may differ from the plans made
        # for the first in any length, count or string, and must still decode as its own
        for tick, scene, seq in (first, second):
            for topic, msgtype, data, want in type_store_messages(tick, scene, dialect, seq):
                assert_same(decoder(data, msgtype), want, f"{dialect.name} {topic}")
        assert decoder.fallbacks == 0


def test_a_string_of_the_same_length_but_other_text_is_not_taken_from_the_plan() -> None:
    tick = build_tick(3, np.random.default_rng(5))
    decoder = cdr_decoder()
    for reason in ("lost", "stop", "lost"):
        step = dataclasses.replace(tick.servo, skip_reason=reason)
        data = bytes(serialize_step("/avs/step", tick, step, wire.CDR).data)
        assert decoder(data, SERVO_STEP_TYPE).skip_reason == reason


def test_the_same_sizes_with_other_joint_names_are_another_layout() -> None:
    names = [("a", "b"), ("a", "c"), ("ab", ""), ("a", "b")]
    decoder = ros1_decoder()
    for seq, pair in enumerate(names):
        header = wire.header_bytes(wire.ROS1, seq, wire.time_bytes(1, 2))
        data = wire.joint_state(wire.ROS1, header, pair, [1.0, 2.0], [])
        message = decoder(data, JOINT_STATE_TYPE)
        assert (message.name, message.header.seq) == (list(pair), seq)
        assert_same(message, ros1_typestore().deserialize_ros1(data, JOINT_STATE_TYPE))


# -- what the plans refuse goes to the type store ------------------------------------------


def tick_message(topic: str, dialect: wire.Dialect = wire.CDR) -> bytes:
    tick = with_links(build_tick(1, np.random.default_rng(8)), np.random.default_rng(9), 2)
    return next(bytes(m.data) for m in serialize_tick(tick, None, dialect) if m.topic == topic)


def test_a_big_endian_cdr_message_is_decoded_by_the_type_store() -> None:
    store = typestore()
    message = store.deserialize_cdr(tick_message("/tf"), TF_MESSAGE_TYPE)
    big_endian = bytes(store.serialize_cdr(message, TF_MESSAGE_TYPE, little_endian=False))
    decoder = cdr_decoder()
    got = decoder(big_endian, TF_MESSAGE_TYPE)
    assert decoder.fallbacks == 1
    assert_same(got, store.deserialize_cdr(big_endian, TF_MESSAGE_TYPE))


#: Offsets in a ServoStep's CDR bytes: 4 encapsulation + 8 stamp + 4 length, then
#: "camera_optical_frame" (20 bytes) and its NUL; step at 40 (aligned), the joint count at 44.
_FRAME_NUL = 4 + 8 + 4 + 20
_JOINT_COUNT = 44


@pytest.mark.parametrize(
    ("name", "damage"),
    [
        ("cut", lambda data: data[: len(data) - 30]),  # e.g. an older schema, shorter
        ("long tail", lambda data: data + bytes(8)),
        ("frame_id without its NUL", lambda data: data[:_FRAME_NUL] + b"X" + data[_FRAME_NUL + 1 :]),
        ("joint count past the end", lambda data: data[:_JOINT_COUNT] + b"\xff\xff\xff\x0f" + data[_JOINT_COUNT + 4 :]),
    ],
)
def test_a_damaged_message_raises_the_type_stores_error_after_a_good_one_made_a_plan(name, damage) -> None:
    good = tick_message("/avs/step")
    assert good[_FRAME_NUL] == 0 and good[_JOINT_COUNT : _JOINT_COUNT + 4] == bytes((6, 0, 0, 0))
    bad = damage(good)
    assert bad != good, name
    decode = MessageDecoder(typestore(), deserialize)
    decode(good, SERVO_STEP_TYPE)
    with pytest.raises(LogError, match="^cannot decode a avs_msgs/msg/ServoStep message: ") as got:
        decode(bad, SERVO_STEP_TYPE)
    assert decode.fallbacks == 1
    with pytest.raises(LogError) as want:
        deserialize(bad, SERVO_STEP_TYPE)
    assert str(got.value) == str(want.value)


def test_a_type_with_fields_the_compiler_leaves_alone_is_decoded_by_the_type_store() -> None:
    store: Typestore = get_typestore(Stores.EMPTY)
    store.register(get_types_from_msg("string<=8 name\nfloat64[] values\n", "test_msgs/msg/Bounded"))
    message = store.types["test_msgs/msg/Bounded"](name="abc", values=np.arange(3.0))
    data = bytes(store.serialize_cdr(message, "test_msgs/msg/Bounded"))
    decoder = MessageDecoder(store, store.deserialize_cdr)
    for _ in range(2):
        assert_same(decoder(data, "test_msgs/msg/Bounded"), store.deserialize_cdr(data, "test_msgs/msg/Bounded"))
    assert decoder.fallbacks == 2


def test_a_topic_whose_every_message_has_its_own_layout_ends_up_with_the_type_store() -> None:
    decoder = ros1_decoder()
    count = unwire._COMPILES_FREE + 5
    for i in range(count):
        data = wire.joint_state(wire.ROS1, wire.header_bytes(wire.ROS1, i, wire.time_bytes(0, i)), (f"j{i}",), [i], [])
        assert decoder(data, JOINT_STATE_TYPE).name == [f"j{i}"]
    assert decoder.fallbacks == count - unwire._COMPILES_FREE


def test_a_decoder_whose_plans_pay_off_keeps_compiling_new_layouts() -> None:
    decoder = ros1_decoder()
    for i in range(2 * unwire._COMPILES_FREE):  # a new layout, then enough messages of it
        header = wire.header_bytes(wire.ROS1, i, wire.time_bytes(0, i))
        data = wire.joint_state(wire.ROS1, header, (f"j{i}",), [i], [])
        for _ in range(unwire._HITS_PER_COMPILE + 1):
            assert decoder(data, JOINT_STATE_TYPE).position.tolist() == [i]
    assert decoder.fallbacks == 0


def test_every_tick_topic_of_the_paper_layout_is_one_plan_per_log(logs) -> None:
    decoder = cdr_decoder()
    with reader._RecordScan(logs["mcap"]) as scan:
        for channel, _, message in scan.messages():
            if channel.topic in ("/joint_states", "/truth/step", "/camera/image"):
                decoder(message.data, TOPICS[channel.topic])
    assert decoder.fallbacks == 0
    assert sum(len(plans) for plans in decoder._plans.values()) == 3


def test_a_message_with_more_values_than_a_plan_holds_is_decoded_by_the_type_store() -> None:
    names = tuple(f"joint{i}" for i in range(unwire._VALUES_MAX))
    data = wire.joint_state(wire.CDR, wire.time_bytes(3, 4), names, np.zeros(len(names)), [])
    decoder = cdr_decoder()
    assert_same(decoder(data, JOINT_STATE_TYPE), typestore().deserialize_cdr(data, JOINT_STATE_TYPE))
    assert decoder.fallbacks == 1


def older_servo_step_store() -> Typestore:
    """A type store whose ServoStep is an older avs's: without shear, aspect and null_share."""
    from avs_cli.logio import msgs

    store = get_typestore(Stores.ROS2_HUMBLE)
    text = msgs.SERVO_STEP_MSG.split("float64 shear")[0]
    store.register(get_types_from_msg(text, SERVO_STEP_TYPE))
    return store


def test_a_message_of_an_older_definition_decodes_by_its_own_definition_and_is_refused_by_ours() -> None:
    older = older_servo_step_store()
    current = deserialize(tick_message("/avs/step"), SERVO_STEP_TYPE)
    fields = {name: getattr(current, name) for name, _ in older.fielddefs[SERVO_STEP_TYPE][1]}
    data = bytes(older.serialize_cdr(older.types[SERVO_STEP_TYPE](**fields), SERVO_STEP_TYPE))
    decoder = MessageDecoder(older, older.deserialize_cdr)
    message = decoder(data, SERVO_STEP_TYPE)
    assert decoder.fallbacks == 0 and not hasattr(message, "shear")
    assert_same(message, older.deserialize_cdr(data, SERVO_STEP_TYPE))
    ours = MessageDecoder(typestore(), deserialize)
    ours(tick_message("/avs/step"), SERVO_STEP_TYPE)  # a plan for the current layout
    with pytest.raises(LogError) as got:
        ours(data, SERVO_STEP_TYPE)
    with pytest.raises(LogError) as want:
        deserialize(data, SERVO_STEP_TYPE)
    assert str(got.value) == str(want.value) and ours.fallbacks == 1
