"""Agent ⇄ server wire protocol, version 1 (JSON text messages on ``/ws/agent``).

The agent connects to ``ws(s)://SERVER/ws/agent`` with the header
``Authorization: Bearer <station token>``. A wrong token closes the socket with code 4401
(``CLOSE_UNAUTHORIZED``); a protocol version the server does not speak, with 4400.

Agent → server::

    {"type": "hello", "protocol": 1, "agent": "nxtlab-agent/0.1",
     "device": {"kind": "sim" | "nxt", "simulated": bool, "name": str,
                "firmware": str | null, "battery_mv": int | null},
     "capabilities": {"max_order": int, "min_ts_ms": int, "references": [...],
                      "max_log_samples": int (optional)},
     "pending_results": [run_id, ...],          # results kept for a server that went away
     "current_run_id": int | null}              # the run still executing after a reconnect
    {"type": "heartbeat", "run_id": int | null, "battery_mv": int | null}
    {"type": "run.started", "run_id": int}
    <binary live frames, see frames.py>
    {"type": "run.result", "run_id": int,
     "outcome": "completed" | "failed" | "stopped" | "interrupted",
     "reason": str | null, "n_samples": int, "columns": ["t_s", "r", "y_deg", "u", ...]}
    <one binary LOG frame with all the samples, sent right after run.result>
    {"type": "station.identified", "ok": bool, "detail": str | null}   # optional, see below

Server → agent::

    {"type": "welcome", "station_id": int, "name": str, "heartbeat_s": float}
    {"type": "run.assign", "run_id": int, "spec": RunSpec-as-dict (hardware.control.spec)}
    {"type": "run.cancel", "run_id": int}
    {"type": "run.ack", "run_id": int}          # the result is stored: the agent may forget it
    {"type": "error", "code": str, "message": str}
    {"type": "station.identify"}                # optional, see below

An agent keeps each finished run's result until it receives ``run.ack`` for it, and sends it
again (``run.result`` + LOG frame) after every reconnect: the server treats results
idempotently by run id (a result delivered again is acknowledged; the first one is kept). A
result for a run the station does not hold is refused with ``error`` code ``result_refused``
and not acknowledged. An agent that reconnects still executing a run (``current_run_id``) that
the server marked interrupted when the connection was lost gets it back as running.

A station token reaches only its own station's runs. A ``current_run_id`` naming a run that the
station does not hold is refused (logged; the agent is sent ``run.cancel`` for it after the
welcome); starts, frames and results for such a run are refused and logged.

Validation. The server checks every message against its schema: ids are integers 1..2**63-1,
``battery_mv`` an integer 0..15000, booleans are booleans, strings are length-bounded and hold
no NUL, ``device.kind`` is ``"sim"`` or ``"nxt"``, ``outcome`` one of the four above, at most
1000 ``pending_results``; unknown fields are ignored. A hello, or any later text message of a
known type, that does not fit closes the connection with 4400 (``CLOSE_BAD_REQUEST``) and the
reason (the agent may reconnect with a valid hello at once). A live frame that is malformed,
has other than 4..12 columns, more than 10,000 samples or a non-finite sample is answered
``error`` code ``bad_frame`` and dropped; the connection stays open. A LOG frame whose columns
or sample count differ from its ``run.result``, with a non-finite sample, or with more samples
than the run can have, is answered ``error`` code ``bad_result``, neither stored nor
acknowledged, and the run it was for ends ``interrupted`` with the reason and the live samples
received.

Optional messages. Version 1 gains messages that an older agent does not know; both sides ignore
(and log) a message type they do not know, so the version stays 1, and the server never relies
on the reply to an optional message: it waits a bounded time, then carries on without it.

- ``station.identify`` asks the agent to make its station noticeable to the people in the lab (a
  brick plays a short tone, also during a run). The agent answers ``station.identified`` with
  ``ok`` (did it work) and a ``detail`` for the instructor (what happened, or why not); a device
  that cannot identify itself answers ``ok: false``. The server waits at most a few seconds.
"""

from __future__ import annotations

import json
from typing import Any

PROTOCOL_VERSION = 1
CLOSE_BAD_REQUEST = 4400
CLOSE_UNAUTHORIZED = 4401
CLOSE_REPLACED = 4409
LOG_COLUMNS = ("t_s", "r", "y_deg", "u")

Message = dict[str, Any]


class MessageError(ValueError):
    """A text message that is not valid JSON, not an object, or lacks its ``type``."""


def encode(message: Message) -> str:
    """Serialize one message to compact JSON text."""
    return json.dumps(message, separators=(",", ":"), allow_nan=False)


def decode(text: str | bytes) -> Message:
    """Parse one message; raises ``MessageError`` when it is not a typed JSON object."""
    try:
        value = json.loads(text)
    except ValueError as err:
        raise MessageError(f"message is not JSON: {err}") from err
    if not isinstance(value, dict) or not isinstance(value.get("type"), str):
        raise MessageError("message must be a JSON object with a string 'type'")
    return value
