"""Decoding Foxglove protobuf messages with google.protobuf, from a schema (a FileDescriptorSet) alone.

Independent of foxglove-sdk's own classes: the schema comes from what a server advertised, from an MCAP
file's schema record, or from ``foxglove.messages.X.get_schema()``.
"""

from __future__ import annotations

from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from google.protobuf.json_format import MessageToDict


def decoder(schema_name: str, file_descriptor_set: bytes) -> Any:
    """The message class called ``schema_name`` (e.g. ``foxglove.SceneUpdate``) built from the schema."""
    files = descriptor_pb2.FileDescriptorSet.FromString(file_descriptor_set)
    pool = descriptor_pool.DescriptorPool()
    for file in files.file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def as_dict(message_class: Any, data: bytes) -> dict[str, Any]:
    """``data`` parsed strictly by ``message_class``, as a dict with the proto field names."""
    message = message_class()
    message.ParseFromString(data)
    return MessageToDict(message, preserving_proto_field_name=True, always_print_fields_with_no_presence=True)
