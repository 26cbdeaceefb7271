"""TLS on the router: server-only TLS (with user/password) and mutual TLS with the ACL naming
certificate common names. Certificates come from a throwaway CA made with `openssl`."""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import pytest
import zenoh

from supervisor.cli import main as cli
from supervisor.deploy import certificates
from supervisor.deploy.zenoh_documents import TlsFiles
from supervisor.wire import keys
from tests.deploy.loopback import client, free_port, start_router, wait_for, write_acl
from tests.deploy.test_router_security import FLEET, Inbox, _flood

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl")
NAMES = ["router", "drone-d1", "drone-d2", "supervisor-sup-1", "detector-cam-1"]


@pytest.fixture(scope="module")
def pki(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("pki")
    ca = certificates.make_ca(d / "ca")
    for n in NAMES:
        certificates.issue(ca, n)
    other = certificates.make_ca(d / "other", name="not-the-fleet-ca")
    certificates.issue(other, "drone-d1")  # same CN, wrong issuer
    return d


def _tls(pki: Path, name: str | None, ca: str = "ca") -> TlsFiles:
    if name is None:
        return TlsFiles(pki / "ca" / "ca.pem")
    return TlsFiles(
        pki / "ca" / "ca.pem", pki / ca / f"{name}.pem", pki / ca / f"{name}.key", mutual=True
    )


def _router_tls(pki: Path) -> list[str]:
    return [
        "--tls-ca",
        str(pki / "ca/ca.pem"),
        "--tls-cert",
        str(pki / "ca/router.pem"),
        "--tls-key",
        str(pki / "ca/router.key"),
    ]


def test_server_tls_with_user_password(pki, tmp_path):
    fleet = tmp_path / "fleet.toml"
    fleet.write_text(FLEET)
    write_acl(tmp_path, fleet)
    port = free_port()
    tls_ep = f"tls/127.0.0.1:{port}"
    router = start_router(
        tmp_path,
        tls_ep,
        *_router_tls(pki),
        "--acl",
        str(tmp_path / "acl.json5"),
        "--usrpwd-dictionary",
        str(tmp_path / "c/usrpwd.dictionary"),
    )
    try:

        def pw(n: str) -> str:
            return (tmp_path / "c" / f"{n}.password").read_text().strip()

        got = Inbox()
        ca_only = TlsFiles(pki / "ca/ca.pem")
        with zenoh.open(client(tls_ep, "drone-d1", pw("drone-d1"), tls=ca_only)) as d1:
            sub = d1.declare_subscriber(keys.cmd_vel_limited("d1"), got)
            cfg = client(tls_ep, "supervisor-sup-1", pw("supervisor-sup-1"), tls=ca_only)
            with zenoh.open(cfg) as sup:
                assert wait_for(
                    lambda: (sup.put(keys.cmd_vel_limited("d1"), b"ok"), got.count(b"ok"))[1], 5
                )
            # trusting another CA: the router's certificate does not verify
            wrong_ca = TlsFiles(pki / "other/ca.pem")
            with pytest.raises(zenoh.ZError):
                zenoh.open(client(tls_ep, "drone-d2", pw("drone-d2"), tls=wrong_ca)).close()
            sub.undeclare()
    finally:
        assert router.stop() == 0


def test_mutual_tls_acl_by_certificate_common_name(pki, tmp_path):
    fleet = tmp_path / "fleet.toml"
    fleet.write_text(FLEET)
    assert cli(["acl", str(fleet), "--auth", "tls", "-o", str(tmp_path / "acl.json5")]) == 0
    port = free_port()
    tls_ep = f"tls/127.0.0.1:{port + 0}"
    router = start_router(
        tmp_path,
        tls_ep,
        *_router_tls(pki),
        "--mtls",
        "--acl",
        str(tmp_path / "acl.json5"),
    )
    got = Inbox()
    try:
        with zenoh.open(client(tls_ep, tls=_tls(pki, "drone-d1"))) as d1:
            sub = d1.declare_subscriber(keys.cmd_vel_limited("d1"), got)
            with zenoh.open(client(tls_ep, tls=_tls(pki, "supervisor-sup-1"))) as sup:
                assert wait_for(
                    lambda: (sup.put(keys.cmd_vel_limited("d1"), b"ok"), got.count(b"ok"))[1], 5
                )
            for rogue in ("drone-d2", "detector-cam-1"):
                with zenoh.open(client(tls_ep, tls=_tls(pki, rogue))) as r:
                    time.sleep(0.2)
                    _flood(r, keys.cmd_vel_limited("d1"), b"rogue")
            for refused in (_tls(pki, None), _tls(pki, "drone-d1", ca="other")):
                with pytest.raises(zenoh.ZError):  # no client certificate / foreign issuer
                    zenoh.open(client(tls_ep, tls=refused)).close()
            sub.undeclare()
    finally:
        assert router.stop() == 0
    print(f"\nmTLS ACL: rogue limited commands delivered = {got.count(b'rogue')}")
    assert got.count(b"rogue") == 0
