"""The real transport: one zenoh session, configured from the fleet config's `[zenoh]`.

Outputs go through `Session.put` with the key as a plain string, never through declared
publishers: with inbound traffic flowing, a process putting on many declared publishers passes
on a fraction of what string-key puts do (8 % against all of 50,000 msg/s on 1,000 keys here;
docs/zenoh-fanout.md, `fleetsafe bench fanout`). A supervisor publishes on two keys per drone
while every drone's inputs stream in, which is exactly that pattern.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import zenoh

from supervisor.service.config import ZenohConfig
from supervisor.service.transport import Callback, Put

JSON = zenoh.Encoding.APPLICATION_JSON
CDR = zenoh.Encoding.APPLICATION_CDR


def zenoh_config(cfg: ZenohConfig) -> zenoh.Config:
    conf = zenoh.Config.from_file(str(cfg.config_file)) if cfg.config_file else zenoh.Config()
    conf.insert_json5("mode", json.dumps(cfg.mode))
    conf.insert_json5("listen/endpoints", json.dumps(list(cfg.listen)))
    conf.insert_json5("connect/endpoints", json.dumps(list(cfg.connect)))
    conf.insert_json5("scouting/multicast/enabled", json.dumps(cfg.multicast_scouting))
    return conf


def string_key_put(
    session: zenoh.Session, key: str, encoding: zenoh.Encoding = JSON, drop: bool = True
) -> Put:
    """A function putting payloads on `key` through `Session.put` with the key as a string
    (the path that scales; see the module docstring). `drop`: congestion control DROP, so a
    slow subscriber never blocks the caller; False for BLOCK (zenoh's default for put)."""
    cc = zenoh.CongestionControl.DROP if drop else zenoh.CongestionControl.BLOCK
    put = session.put

    def send(payload: bytes) -> None:
        put(key, payload, encoding=encoding, congestion_control=cc)

    return send


class ZenohTransport:
    def __init__(self, cfg: ZenohConfig) -> None:
        self.session = zenoh.open(zenoh_config(cfg))
        self._entities: list[Any] = []

    def subscribe(self, key_expr: str, callback: Callback) -> None:
        def on_sample(sample: zenoh.Sample) -> None:
            callback(str(sample.key_expr), sample.payload.to_bytes())

        # Direct (not indirect) callbacks: run on zenoh's receive thread, so inputs from one
        # link keep their order across subscribers (a pose published before its command is
        # ingested before it), and there is no thread hop. They only enqueue.
        handler = zenoh.handlers.Callback(on_sample, indirect=False)
        self._entities.append(self.session.declare_subscriber(key_expr, handler))

    def publisher(self, key: str, cdr: bool = False) -> Put:
        return string_key_put(self.session, key, CDR if cdr else JSON)

    def queryable(self, key: str, reply: Callable[[], bytes]) -> None:
        def on_query(query: zenoh.Query) -> None:
            query.reply(key, reply(), encoding=JSON)

        self._entities.append(self.session.declare_queryable(key, on_query))

    def liveliness_token(self, key: str) -> None:
        self._entities.append(self.session.liveliness().declare_token(key))

    def close(self) -> None:
        for e in self._entities:
            e.undeclare()
        self._entities.clear()
        self.session.close()
