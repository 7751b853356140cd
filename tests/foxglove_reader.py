"""A second reader of the viewer's channels: the ``mcap`` package's reader and ``protobuf``.

Nothing here uses the project's writer or the foxglove-sdk: each message is decoded against
the schema record the file itself carries (a protobuf FileDescriptorSet, or a JSON Schema),
as Foxglove does, so a test built on it checks what a stranger's tool would see.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.unknown_fields import UnknownFieldSet
from mcap.reader import make_reader


def message_class(name: str, descriptor_set: bytes) -> type:
    """The protobuf class of message ``name`` from a serialised FileDescriptorSet."""
    files = descriptor_pb2.FileDescriptorSet.FromString(descriptor_set)
    pool = descriptor_pool.DescriptorPool()
    for f in files.file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(name))


def _unknown(msg: Any) -> bool:
    """Whether ``msg`` or any message inside it holds fields its schema does not name."""
    if len(UnknownFieldSet(msg)):
        return True
    for fd, value in msg.ListFields():
        if fd.type == fd.TYPE_MESSAGE:
            items = value if fd.is_repeated else [value]
            if any(_unknown(v) for v in items):
                return True
    return False


def check_json(value: Any, schema: dict[str, Any]) -> None:
    """The subset of JSON Schema our schemas use: object, required, typed or enum fields."""
    assert schema["type"] == "object" and isinstance(value, dict)
    assert set(schema["required"]) <= set(value)
    types = {"integer": int, "number": (int, float), "string": str}
    for key, spec in schema["properties"].items():
        if key not in value:
            continue
        if "enum" in spec:
            assert value[key] in spec["enum"], (key, value[key])
        else:
            assert isinstance(value[key], types[spec["type"]]), (key, value[key])


def decode_viewer_channels(path: Path) -> tuple[dict[str, str], dict[str, list[Any]]]:
    """(topic -> schema name, topic -> decoded messages) for every channel with a schema."""
    schemas: dict[str, str] = {}
    out: dict[str, list[Any]] = defaultdict(list)
    classes: dict[int, type] = {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if schema is None or channel.schema_id == 0:
                continue
            schemas[channel.topic] = schema.name
            if schema.encoding == "protobuf":
                assert channel.message_encoding == "protobuf"
                if schema.id not in classes:
                    classes[schema.id] = message_class(schema.name, schema.data)
                msg = classes[schema.id].FromString(message.data)
                # every byte understood: nothing decoded as an unknown field, anywhere
                assert not _unknown(msg), channel.topic
                out[channel.topic].append(msg)
            else:
                assert (schema.encoding, channel.message_encoding) == ("jsonschema", "json")
                value = json.loads(message.data)
                check_json(value, json.loads(schema.data))
                out[channel.topic].append(value)
    return schemas, dict(out)
