"""MCAP schemas for retrace's msgpack messages, generated from the dataclasses in
:mod:`retrace.messages` (one source of truth: nothing here lists fields by hand).

Each message type becomes a JSON Schema (MCAP schema encoding ``jsonschema``) that documents the
msgpack map: the envelope (``type``, ``v``, ``seq``, ``stamp_ns``, ``frame_id``), every field with
its type, whether it is required, and the docstring of the class. The message encoding stays
``msgpack`` (registered in the MCAP format registry); the schema is documentation and a contract.
"""

from __future__ import annotations

import json
import types
import typing
from typing import Any

from retrace import messages

MESSAGE_ENCODING = "msgpack"
SCHEMA_ENCODING = "jsonschema"
#: Schema name for payloads that are not a known retrace message (foreign publishers).
UNKNOWN_SCHEMA = "retrace.Unknown"


def _json_type(tp: Any) -> dict[str, Any]:
    """The JSON Schema fragment of one field annotation (msgpack bin → contentEncoding)."""
    origin = typing.get_origin(tp)
    if tp is float:
        return {"type": "number"}
    if tp is int:
        return {"type": "integer"}
    if tp is bool:
        return {"type": "boolean"}
    if tp is str:
        return {"type": "string"}
    if tp is bytes:
        return {"type": "string", "contentEncoding": "msgpack-bin"}
    if origin is tuple:
        return {"type": "array", "items": _json_type(typing.get_args(tp)[0])}
    if origin is dict:
        return {"type": "object", "additionalProperties": _json_type(typing.get_args(tp)[1])}
    if origin in (typing.Union, types.UnionType):
        return {"anyOf": [{"type": "null"} if a is type(None) else _json_type(a) for a in typing.get_args(tp)]}
    return {}


def json_schema(cls: type[messages.Message]) -> dict[str, Any]:
    """JSON Schema of the msgpack map that :func:`messages.encode` produces for ``cls``."""
    properties: dict[str, Any] = {
        "type": {"const": cls.SCHEMA, "description": "message type (schema name)"},
        "v": {"const": cls.VERSION, "description": "schema major version"},
    }
    required = ["type", "v"]
    for name, tp, is_required in cls.fields_spec():
        properties[name] = _json_type(tp)
        if is_required:
            required.append(name)
    properties["stamp_ns"]["description"] = "acquisition/validity time, ns since the UNIX epoch"
    properties["seq"]["description"] = "per-publisher sequence number"
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": cls.schema_name(),
        "description": " ".join((cls.__doc__ or "").split()),
        "type": "object",
        "properties": properties,
        "required": required,
        "additionalProperties": True,
    }


def schema_for_type(type_name: str | None) -> tuple[str, str, bytes]:
    """(schema name, schema encoding, schema data) for a payload's ``type`` field.

    Unknown or unreadable types get a self-describing empty schema named ``retrace.Unknown``.
    """
    cls = messages.MESSAGE_TYPES.get(type_name or "")
    if cls is None:
        return UNKNOWN_SCHEMA, "", b""
    return cls.schema_name(), SCHEMA_ENCODING, json.dumps(json_schema(cls), indent=1).encode()


def message_class(schema_name: str) -> type[messages.Message] | None:
    """The message class of an MCAP schema name like ``retrace.Image/1`` (None if unknown)."""
    name, _, version = schema_name.partition("/")
    cls = messages.MESSAGE_TYPES.get(name)
    if cls is None or (version and version != str(cls.VERSION)):
        return None
    return cls
