"""Opening a zenoh session, and knowing afterwards that this process opened one.

zenoh's runtime threads (acc-N, app-N, net-N, rx-N, tx-N) are started by native code from
inside `zenoh.open` and, some of them, after it returns; `threading` never sees them and they
outlive the session. A process that has opened a session must never fork ("never fork after
opening a session"): the child would copy their locks mid-state. Looking for the threads cannot
tell that reliably (they may not have appeared yet), so every opener in the project goes through
`open_session`, which sets a process-wide flag *before* calling `zenoh.open`; `session_opened()`
reads it and is never reset. This module does not import zenoh until a session is opened or a
client config made, so asking costs a process nothing.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import zenoh

_opened = False


def open_session(conf: zenoh.Config) -> zenoh.Session:
    """`zenoh.open(conf)`, remembered: from now on this process counts as having zenoh's
    runtime (even if the open fails, it may have started threads)."""
    global _opened
    _opened = True
    import zenoh

    return zenoh.open(conf)


def session_opened() -> bool:
    """Whether `open_session` was ever called in this process."""
    return _opened


def client_config(endpoint: str, base_file: str | Path | None = None) -> zenoh.Config:
    """A zenoh client that connects to `endpoint` only (multicast scouting off), laid over the
    JSON5 file `base_file` when given (TLS certificates, user/password)."""
    import zenoh

    conf = zenoh.Config.from_file(str(base_file)) if base_file else zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return conf
