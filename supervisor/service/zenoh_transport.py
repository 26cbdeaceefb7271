"""The real transport: one zenoh session, configured from the fleet config's `[zenoh]`."""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Any

import zenoh

from supervisor.service.config import ZenohConfig
from supervisor.service.transport import Callback, Put
from supervisor.zenoh_session import open_session

JSON = zenoh.Encoding.APPLICATION_JSON
CDR = zenoh.Encoding.APPLICATION_CDR


def zenoh_config(cfg: ZenohConfig) -> zenoh.Config:
    conf = zenoh.Config.from_file(str(cfg.config_file)) if cfg.config_file else zenoh.Config()
    conf.insert_json5("mode", json.dumps(cfg.mode))
    conf.insert_json5("listen/endpoints", json.dumps(list(cfg.listen)))
    conf.insert_json5("connect/endpoints", json.dumps(list(cfg.connect)))
    conf.insert_json5("scouting/multicast/enabled", json.dumps(cfg.multicast_scouting))
    return conf


class ZenohTransport:
    def __init__(self, cfg: ZenohConfig) -> None:
        self.session = open_session(zenoh_config(cfg))
        self._entities: list[Any] = []
        self._publishers: dict[str, zenoh.Publisher] = {}

    def subscribe(self, key_expr: str, callback: Callback) -> None:
        def on_sample(sample: zenoh.Sample) -> None:
            callback(str(sample.key_expr), sample.payload.to_bytes())

        # Direct (not indirect) callbacks: run on zenoh's receive thread, so inputs from one
        # link keep their order across subscribers (a pose published before its command is
        # ingested before it), and there is no thread hop. They only enqueue.
        handler = zenoh.handlers.Callback(on_sample, indirect=False)
        self._entities.append(self.session.declare_subscriber(key_expr, handler))

    def publisher(self, key: str, cdr: bool = False) -> Put:
        pub = self._publishers.get(key)
        if pub is None:
            pub = self.session.declare_publisher(
                key,
                encoding=CDR if cdr else JSON,
                congestion_control=zenoh.CongestionControl.DROP,
            )
            self._publishers[key] = pub
        return pub.put

    def queryable(self, key: str, reply: Callable[[], bytes]) -> None:
        def on_query(query: zenoh.Query) -> None:
            query.reply(key, reply(), encoding=JSON)

        self._entities.append(self.session.declare_queryable(key, on_query))

    def liveliness_token(self, key: str) -> None:
        self._entities.append(self.session.liveliness().declare_token(key))

    def close(self) -> None:
        for e in self._entities:
            e.undeclare()
        for p in self._publishers.values():
            p.undeclare()
        self._entities.clear()
        self._publishers.clear()
        self.session.close()
