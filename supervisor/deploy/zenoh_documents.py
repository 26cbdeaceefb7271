"""zenoh configuration documents for a deployment: plain dicts, written as JSON (valid JSON5).

The same document configures the in-process router of `fleetsafe router`, a stock `zenohd -c`,
and (with `client_document`) the supervisors, drones and detectors that connect to it. Only
options that the `eclipse-zenoh` 1.10 wheel was tested to honour are produced here:
`tcp/` and `tls/` endpoints, TLS with a private CA (server-only or mutual), user/password
authentication (`transport/auth/usrpwd`), the link lease and keep-alive, and `access_control`.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import zenoh

# The lease a process advertises bounds how long the others take to declare it dead when it
# freezes or its link is cut (a killed process is seen at once: its TCP connection closes).
DEFAULT_LEASE_MS = 1000
DEFAULT_KEEP_ALIVE = 4  # keep-alives per lease


@dataclass(frozen=True)
class TlsFiles:
    """PEM files. `certificate`/`private_key` are this process's own (required for a listener,
    and for a client under mutual TLS); `root_ca` verifies the other side."""

    root_ca: Path
    certificate: Path | None = None
    private_key: Path | None = None
    mutual: bool = False

    def check(self, *, listener: bool) -> None:
        own = (self.certificate, self.private_key)
        if (listener or self.mutual) and None in own:
            raise ValueError("TLS: a certificate and its private key are required here")
        for p in (self.root_ca, *own):
            if p is not None and not Path(p).is_file():
                raise ValueError(f"TLS: {p}: no such file")


@dataclass(frozen=True)
class UserPassword:
    """This process's credentials, and (for a router) the file of accepted `user:password`."""

    user: str | None = None
    password: str | None = None
    dictionary_file: Path | None = None


def _tls_section(tls: TlsFiles, *, listener: bool) -> dict[str, Any]:
    tls.check(listener=listener)
    own = "listen" if listener else "connect"
    section: dict[str, Any] = {"root_ca_certificate": str(Path(tls.root_ca).resolve())}
    if tls.certificate is not None and tls.private_key is not None:
        section[f"{own}_certificate"] = str(Path(tls.certificate).resolve())
        section[f"{own}_private_key"] = str(Path(tls.private_key).resolve())
    section["enable_mtls"] = tls.mutual
    return section


def _usrpwd_section(auth: UserPassword) -> dict[str, Any]:
    section: dict[str, Any] = {}
    if auth.user is not None:
        section["user"] = auth.user
        section["password"] = auth.password or ""
    if auth.dictionary_file is not None:
        path = Path(auth.dictionary_file)
        if not path.is_file():
            raise ValueError(f"usrpwd: {path}: no such file")
        section["dictionary_file"] = str(path.resolve())
    return section


def _link(lease_ms: int, keep_alive: int) -> dict[str, Any]:
    if not 100 <= lease_ms <= 600_000 or not 1 <= keep_alive <= 100:
        raise ValueError("lease_ms must be in [100, 600000] and keep_alive in [1, 100]")
    return {"tx": {"lease": int(lease_ms), "keep_alive": int(keep_alive)}}


def router_document(
    listen: Sequence[str],
    *,
    connect: Sequence[str] = (),
    tls: TlsFiles | None = None,
    auth: UserPassword | None = None,
    access_control: Mapping[str, Any] | None = None,
    lease_ms: int = DEFAULT_LEASE_MS,
    keep_alive: int = DEFAULT_KEEP_ALIVE,
) -> dict[str, Any]:
    if not listen:
        raise ValueError("a router needs at least one listen endpoint")
    if any(e.startswith("tls/") for e in listen) and tls is None:
        raise ValueError("a tls/ endpoint needs --tls-ca, --tls-cert and --tls-key")
    transport: dict[str, Any] = {"link": _link(lease_ms, keep_alive)}
    if tls is not None:
        transport["link"]["tls"] = _tls_section(tls, listener=True)
    if auth is not None:
        transport["auth"] = {"usrpwd": _usrpwd_section(auth)}
    doc: dict[str, Any] = {
        "mode": "router",
        "listen": {"endpoints": list(listen)},
        "connect": {"endpoints": list(connect)},
        "scouting": {"multicast": {"enabled": False}},
        "transport": transport,
    }
    if access_control is not None:
        doc["access_control"] = dict(access_control)
    return doc


def client_document(
    connect: Sequence[str],
    *,
    mode: str = "client",
    listen: Sequence[str] = (),
    tls: TlsFiles | None = None,
    auth: UserPassword | None = None,
    lease_ms: int = DEFAULT_LEASE_MS,
    keep_alive: int = DEFAULT_KEEP_ALIVE,
) -> dict[str, Any]:
    """A supervisor's, drone's or detector's session joining the router at `connect`."""
    if mode not in ("client", "peer"):
        raise ValueError("mode must be client or peer")
    transport: dict[str, Any] = {"link": _link(lease_ms, keep_alive)}
    if tls is not None:
        transport["link"]["tls"] = _tls_section(tls, listener=False)
    if auth is not None:
        transport["auth"] = {"usrpwd": _usrpwd_section(auth)}
    return {
        "mode": mode,
        "connect": {"endpoints": list(connect)},
        "listen": {"endpoints": list(listen)},
        "scouting": {"multicast": {"enabled": False}},
        "transport": transport,
    }


def leaves(doc: Mapping[str, Any], prefix: str = "") -> Iterator[tuple[str, Any]]:
    """(path, value) for every non-object value: what `Config.insert_json5` takes."""
    for key, value in doc.items():
        path = f"{prefix}/{key}" if prefix else key
        if isinstance(value, Mapping) and value and key != "access_control":
            yield from leaves(value, path)
        else:
            yield path, value


def to_config(doc: Mapping[str, Any], base: zenoh.Config | None = None) -> zenoh.Config:
    """A zenoh.Config: `doc` laid over `base` (a file's config) or over zenoh's defaults."""
    conf = base if base is not None else zenoh.Config()
    for path, value in leaves(doc):
        conf.insert_json5(path, json.dumps(value))
    return conf


def dumps(doc: Mapping[str, Any], comment: str = "") -> str:
    """The document as a file for `zenohd -c`: JSON is valid JSON5; `//` comments on top."""
    head = "".join(f"// {line}\n" for line in comment.splitlines())
    return head + json.dumps(doc, indent=2, sort_keys=False) + "\n"
