"""Decoding what the Foxglove side sends with implementations that are not foxglove-sdk's:
``protobuf`` for the SDK's built-in schemas (from the FileDescriptorSet each channel carries)
and ``jsonschema`` for our JSON channels."""

from __future__ import annotations

import json
from typing import Any

import jsonschema
from google.protobuf import descriptor_pb2, descriptor_pool, json_format, message_factory


class Decoder:
    """Decodes messages of channels by (schema name, schema encoding, schema bytes)."""

    def __init__(self) -> None:
        self.pool = descriptor_pool.DescriptorPool()
        self._classes: dict[str, Any] = {}
        self._validators: dict[str, jsonschema.protocols.Validator] = {}

    def add(self, key: str, encoding: str, schema_name: str, schema_encoding: str, schema: bytes) -> None:
        """Register the channel ``key``; raises if its schema cannot be read."""
        if encoding == "protobuf":
            assert schema_encoding == "protobuf", (key, schema_encoding)
            files = descriptor_pb2.FileDescriptorSet.FromString(schema)
            for file in files.file:
                try:
                    self.pool.FindFileByName(file.name)
                except KeyError:
                    self.pool.Add(file)
            self._classes[key] = message_factory.GetMessageClass(self.pool.FindMessageTypeByName(schema_name))
        elif encoding == "json":
            assert schema_encoding == "jsonschema", (key, schema_encoding)
            document = json.loads(schema)
            jsonschema.Draft202012Validator.check_schema(document)
            assert document["properties"], f"{key}: empty JSON schema"
            self._validators[key] = jsonschema.Draft202012Validator(document)
        else:
            raise AssertionError(f"{key}: unexpected encoding {encoding!r}")

    def decode(self, key: str, data: bytes) -> dict[str, Any]:
        """The message as a dict; raises if it does not parse or does not match its schema."""
        if key in self._classes:
            message = self._classes[key].FromString(data)
            return json_format.MessageToDict(message, preserving_proto_field_name=True)
        value = json.loads(data)
        self._validators[key].validate(value)
        return value
