"""Parameters of the control services (``select``, ``gains``), carried as a msgpack map payload.

The services also read Zenoh selector parameters (``?name=smc``), but ``Bus.serve`` cannot yet
read those (it calls ``Parameters.items()``, which zenoh 1.10 lacks), so the tools send the
payload form. Both forms merge; the payload wins.
"""

from __future__ import annotations

import msgpack

MAX_PARAMS = 64


def pack_params(params: dict[str, str]) -> bytes:
    """The payload form of ``params``."""
    return msgpack.packb({str(k): str(v) for k, v in params.items()}, use_bin_type=True)


def request_params(params: dict[str, str], payload: bytes | None) -> dict[str, str]:
    """Selector parameters merged with a payload map; ValueError if the payload is not one."""
    merged = dict(params)
    if payload:
        try:
            body = msgpack.unpackb(payload, raw=False)
        except Exception as exc:  # msgpack raises several unrelated types
            raise ValueError(f"parameters payload is not msgpack ({type(exc).__name__})") from None
        if not isinstance(body, dict) or len(body) > MAX_PARAMS or not all(
            isinstance(k, str) and isinstance(v, str) for k, v in body.items()
        ):
            raise ValueError("parameters payload must be a map of up to 64 string pairs")
        merged.update(body)
    return merged
