"""The log's own type store holds exactly what ROS 2 Humble's store says of every type an avs
log uses, without importing Humble's 150 types at every run's start."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys import Stores, get_typestore

from avs_cli.logio import convert, msgs


def test_every_standard_type_is_humbles_field_for_field_and_hash_for_hash():
    ours, humble = convert.typestore(), get_typestore(Stores.ROS2_HUMBLE)
    assert set(msgs.STANDARD_MSGS) <= set(humble.fielddefs)
    for typename in msgs.STANDARD_MSGS:
        assert ours.fielddefs[typename] == humble.fielddefs[typename], typename
        assert ours.hash_rihs01(typename) == humble.hash_rihs01(typename), typename


def test_the_store_closes_over_every_schema_a_log_writes():
    store = convert.typestore()
    assert set(msgs.SCHEMAS) <= set(store.fielddefs)
    for typename, (_, fields) in store.fielddefs.items():  # every field's type is in the store too
        for _, (kind, detail) in fields:
            if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
                kind, detail = detail[0]
            if kind == Nodetype.NAME:
                assert detail in store.fielddefs, (typename, detail)


def test_a_message_serialises_to_the_same_bytes_as_with_humbles_store():
    ours, humble = convert.typestore(), convert.humble_typestore()
    encoded = []
    for store in (ours, humble):
        T = store.types
        image = T[msgs.IMAGE_TYPE](
            header=T[msgs.HEADER_TYPE](stamp=T[msgs.TIME_TYPE](sec=3, nanosec=7), frame_id="camera"),
            height=2, width=3, encoding="mono8", is_bigendian=0, step=3, data=np.arange(6, dtype=np.uint8))
        encoded.append(bytes(store.serialize_cdr(image, msgs.IMAGE_TYPE)))
    assert encoded[0] == encoded[1]


def test_a_standard_type_no_log_uses_still_decodes():
    humble = get_typestore(Stores.ROS2_HUMBLE)
    Bool = humble.types["std_msgs/msg/Bool"]
    data = humble.serialize_cdr(Bool(data=True), "std_msgs/msg/Bool")
    assert convert.deserialize(data, "std_msgs/msg/Bool").data is True


def test_building_the_logs_type_store_does_not_import_humbles_whole_store():
    script = ("import sys; from avs_cli.logio import convert; convert.typestore(); "
              "print('rosbags.typesys.stores.ros2_humble' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"
