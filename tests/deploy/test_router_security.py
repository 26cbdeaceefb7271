"""`fleetsafe router` with `fleetsafe acl`: real router process, real client sessions.

A message reaches a subscriber only when the router lets it in from the publisher and out to
the subscriber. The rogue publishers here are: another drone's identity, a detector's, an
observer's (all authenticated, refused by the ACL), a wrong password and no credentials (refused
at the handshake).
"""

from __future__ import annotations

import contextlib
import json
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh

from supervisor.cli import main as cli
from supervisor.deploy import acl
from supervisor.deploy import zenoh_documents as docs
from supervisor.service.config import parse_config
from supervisor.wire import keys
from tests.deploy.loopback import Proc, client, free_port, start_router, wait_for, write_acl

FLEET = """
supervisor_id = "sup-1"
[[sources]]
id = "cam-1"
[[drones]]
id = "d1"
[[drones]]
id = "d2"
[[drones]]
id = "r1"
codec = "ros2"
ros_namespace = "robots/r1"
"""
ATTEMPTS = 50


class Inbox:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.payloads: list[bytes] = []

    def __call__(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.payloads.append(sample.payload.to_bytes())

    def count(self, prefix: bytes) -> int:
        with self.lock:
            return sum(p.startswith(prefix) for p in self.payloads)


@pytest.fixture()
def secured(tmp_path: Path) -> Iterator[tuple[str, Path, Proc]]:
    fleet = tmp_path / "fleet.toml"
    fleet.write_text(FLEET)
    creds = tmp_path / "creds"
    out = tmp_path / "acl.json5"
    argv = ["acl", str(fleet), "--supervisor", "sup-1", "--observer", "ops"]
    assert cli([*argv, "-o", str(out), "--credentials-dir", str(creds)]) == 0
    port = free_port()
    router = start_router(
        tmp_path, port, "--acl", str(out), "--usrpwd-dictionary", str(creds / "usrpwd.dictionary")
    )
    try:
        yield f"tcp/127.0.0.1:{port}", creds, router
    finally:
        assert router.stop() == 0


def _as(endpoint: str, creds: Path, name: str) -> zenoh.Config:
    return client(endpoint, name, (creds / f"{name}.password").read_text().strip())


def _flood(session: zenoh.Session, key: str, tag: bytes, n: int = ATTEMPTS) -> None:
    pub = session.declare_publisher(key)
    for i in range(n):
        pub.put(tag + str(i).encode())
    time.sleep(0.3)
    pub.undeclare()


def test_only_the_supervisor_reaches_a_drone_s_limited_command(secured):
    endpoint, creds, _ = secured
    d1_inbox, d2_inbox, sup_inbox = Inbox(), Inbox(), Inbox()
    limited = keys.cmd_vel_limited("d1")
    with contextlib.ExitStack() as stack:
        d1 = stack.enter_context(zenoh.open(_as(endpoint, creds, "drone-d1")))
        d2 = stack.enter_context(zenoh.open(_as(endpoint, creds, "drone-d2")))
        sup = stack.enter_context(zenoh.open(_as(endpoint, creds, "supervisor-sup-1")))
        subs = [
            d1.declare_subscriber(limited, d1_inbox),
            d2.declare_subscriber(limited, d2_inbox),  # d2 eavesdropping on d1
            sup.declare_subscriber(keys.ALL_POSES, sup_inbox),
        ]
        # the legitimate path works (bounded warm-up while declarations propagate)
        assert wait_for(lambda: (sup.put(limited, b"warm"), d1_inbox.count(b"warm"))[1] > 0, 5.0)
        assert wait_for(lambda: (d1.put(keys.pose("d1"), b"p"), sup_inbox.count(b"p"))[1] > 0, 5)
        _flood(sup, limited, b"legit")
        for name in ("drone-d2", "detector-cam-1", "observer-ops"):
            with zenoh.open(_as(endpoint, creds, name)) as rogue:
                time.sleep(0.2)
                _flood(rogue, limited, b"rogue")
                _flood(rogue, keys.pose("d1"), b"spoofed-pose")
        for user, password in (("drone-d1", "wrong"), (None, None)):
            with pytest.raises(zenoh.ZError):
                zenoh.open(client(endpoint, user, password)).close()
        for s in subs:
            s.undeclare()
    rogue_accepted = d1_inbox.count(b"rogue")
    print(f"\nrouter ACL: rogue limited commands delivered = {rogue_accepted} of {3 * ATTEMPTS}")
    assert d1_inbox.count(b"legit") == ATTEMPTS
    assert rogue_accepted == 0
    assert d2_inbox.count(b"") == 0  # a drone cannot read another's commands
    assert sup_inbox.count(b"spoofed-pose") == 0  # nor can anyone but d1 publish its pose


def test_generated_document_shape():
    config = parse_config({"drones": [{"id": "d1"}], "sources": [{"id": "cam"}]})
    people = acl.principals(config, ["s1", "s2"])
    block = acl.access_control(people, "both")
    rule_ids = [r["id"] for r in block["rules"]]
    assert len(rule_ids) == len(set(rule_ids))
    assert block["default_permission"] == "deny"
    assert {s["id"] for s in block["subjects"]} == {
        "drone-d1",
        "detector-cam",
        "supervisor-s1",
        "supervisor-s2",
    }
    assert all(s["usernames"] == s["cert_common_names"] == [s["id"]] for s in block["subjects"])
    drone_rules = [r for r in block["rules"] if r["id"].startswith("drone-d1/")]
    for r in drone_rules:  # its own keys only, but for being told of subscriptions and stops
        if r["messages"] != ["declare_subscriber"] or r["flows"] != ["egress"]:
            assert all("/d1/" in k or k.startswith("fleetsafe/stops/") for k in r["key_exprs"]), r
    # only operators and interlocks may put stops; only operators releases
    stop_putters = {
        r["id"].split("/")[0]
        for r in block["rules"]
        if "put" in r["messages"] and r["flows"] == ["ingress"]
        and any(k.startswith("fleetsafe/stops/") for k in r["key_exprs"])
    }  # fmt: skip
    assert stop_putters == set()  # this config names no operator
    # only supervisors may put limited commands
    putters = {
        r["id"].split("/")[0]
        for r in block["rules"]
        if "put" in r["messages"]
        and r["flows"] == ["ingress"]
        and any("cmd_vel_limited" in k for k in r["key_exprs"])
    }
    assert putters == {"supervisor-s1", "supervisor-s2"}
    with pytest.raises(ValueError, match="duplicate"):
        acl.principals(config, ["s1", "s1"])


def test_written_config_is_what_a_stock_zenohd_would_load(tmp_path):
    """`--write-config` output, opened as a router by zenoh itself, enforces the same ACL."""
    fleet = tmp_path / "fleet.toml"
    fleet.write_text(FLEET)
    write_acl(tmp_path, fleet)
    port = free_port()
    out = tmp_path / "zenohd.json5"
    assert (
        cli(
            [
                "router",
                "--listen",
                f"tcp/127.0.0.1:{port}",
                "--acl",
                str(tmp_path / "acl.json5"),
                "--usrpwd-dictionary",
                str(tmp_path / "c/usrpwd.dictionary"),
                "--write-config",
                str(out),
            ]
        )
        == 0
    )
    conf = zenoh.Config.from_file(str(out))
    assert json.loads(conf.get_json("mode")) == "router"
    assert json.loads(conf.get_json("access_control/default_permission")) == "deny"
    endpoint = f"tcp/127.0.0.1:{port}"
    got = Inbox()
    with zenoh.open(conf), zenoh.open(_as(endpoint, tmp_path / "c", "drone-d1")) as d1:
        sub = d1.declare_subscriber(keys.cmd_vel_limited("d1"), got)
        with zenoh.open(_as(endpoint, tmp_path / "c", "drone-d2")) as d2:
            time.sleep(0.3)
            _flood(d2, keys.cmd_vel_limited("d1"), b"rogue")
        with zenoh.open(_as(endpoint, tmp_path / "c", "supervisor-sup-1")) as sup:
            assert wait_for(
                lambda: (sup.put(keys.cmd_vel_limited("d1"), b"ok"), got.count(b"ok"))[1] > 0,
                5.0,
            )
        sub.undeclare()
    assert got.count(b"rogue") == 0


def test_configuration_errors_exit_2(tmp_path, capsys):
    assert cli(["router", "--listen", "tls/127.0.0.1:1"]) == 2
    assert "tls/ endpoint" in capsys.readouterr().err
    bad = tmp_path / "acl.json5"
    bad.write_text("{ mode: 'peer' }")
    assert cli(["router", "--acl", str(bad)]) == 2
    assert cli(["acl", str(tmp_path / "missing.toml")]) == 2
    with pytest.raises(ValueError):
        docs.client_document(["tcp/127.0.0.1:1"], lease_ms=10)


def test_router_warns_when_the_acl_names_identities_nobody_can_present():
    from supervisor.deploy.router import warnings

    config = parse_config({"drones": [{"id": "d1"}]})
    block = acl.access_control(acl.principals(config), "both")
    doc = docs.router_document(["tcp/127.0.0.1:1"], access_control=block)
    assert len(warnings(doc)) == 2
    assert warnings(docs.router_document(["tcp/127.0.0.1:1"])) == []


def test_router_stops_cleanly_on_sigint(tmp_path):
    import signal

    router = start_router(tmp_path, free_port())
    router.signal(signal.SIGINT)
    assert router.popen.wait(timeout=10.0) == 0
    assert router.next_line(lambda s: "stopped" in s, 5.0)


ROUTER_WARNINGS = {
    "users": "the ACL names users but there is no --usrpwd-dictionary",
    "certs": "the ACL names certificates but --mtls is off",
}


@pytest.mark.parametrize(
    ("auth", "dictionary", "mtls", "expected"),
    [
        ("usrpwd", True, False, set()),
        ("usrpwd", False, False, {"users"}),
        ("usrpwd", False, True, {"users"}),
        ("tls", False, True, set()),
        ("tls", False, False, {"certs"}),
        ("tls", True, False, {"certs"}),
        ("both", True, True, set()),
        ("both", True, False, {"certs"}),
        ("both", False, True, {"users"}),
        ("both", False, False, {"users", "certs"}),
    ],
)
def test_router_warns_only_about_the_identity_nobody_can_present(
    tmp_path, capsys, auth, dictionary, mtls, expected
):
    """The ACL goes through `fleetsafe acl` and zenoh's own parser (which gives every subject
    every member, null when absent), then through `fleetsafe router --write-config`."""
    fleet = tmp_path / "fleet.toml"
    fleet.write_text(FLEET)
    acl_file = tmp_path / "acl.json5"
    args = ["acl", str(fleet), "--auth", auth, "-o", str(acl_file)]
    assert cli([*args, "--credentials-dir", str(tmp_path / "creds")]) == 0
    router = ["router", "--acl", str(acl_file), "--write-config", str(tmp_path / "r.json5")]
    if dictionary:
        router += ["--usrpwd-dictionary", str(tmp_path / "creds" / "usrpwd.dictionary")]
    if mtls:
        pems = {name: tmp_path / f"{name}.pem" for name in ("ca", "cert", "key")}
        for pem in pems.values():
            pem.write_text("-----BEGIN PLACEHOLDER-----\n")
        router += ["--tls-ca", str(pems["ca"]), "--tls-cert", str(pems["cert"])]
        router += ["--tls-key", str(pems["key"]), "--mtls"]
    capsys.readouterr()
    assert cli(router) == 0
    err = capsys.readouterr().err
    got = {name for name, text in ROUTER_WARNINGS.items() if text in err}
    assert got == expected, err
    assert err.count("warning:") == len(expected), err
