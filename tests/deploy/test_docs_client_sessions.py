"""docs/deploy.md's "Client sessions" examples work as written: each JSON5 block, with only its
paths and password filled in, is the zenoh config file a drone's session starts from (the shim's
own `ZenohSettings.config()`), and that session joins a real router process secured that way and
receives the supervisor's limited command through the ACL."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
import zenoh

from supervisor.cli import main as cli
from supervisor.deploy import certificates
from supervisor.deploy.zenoh_documents import TlsFiles
from supervisor.shim.node import ZenohSettings
from supervisor.wire import keys
from tests.deploy.loopback import client, free_port, start_router, wait_for, write_acl
from tests.deploy.test_router_security import FLEET, Inbox

REPO = Path(__file__).resolve().parents[2]
BLOCKS = re.findall(r"```json5\n(.*?)```", (REPO / "docs" / "deploy.md").read_text(), re.DOTALL)

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl")


@pytest.fixture(scope="module")
def pki(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("pki")
    ca = certificates.make_ca(d / "ca")
    for name in ("router", "drone-d1", "supervisor-sup-1"):
        certificates.issue(ca, name)
    return d / "ca"


def example(mode: str) -> str:
    """The docs' block for `mode`: user/password, TLS, or mutual TLS, in that order."""
    assert len(BLOCKS) >= 3, "docs/deploy.md lost its client-session examples"
    return BLOCKS[{"usrpwd": 0, "tls": 1, "mtls": 2}[mode]]


def drone_session(tmp: Path, block: str, endpoint: str) -> zenoh.Session:
    path = tmp / "drone-d1.json5"
    path.write_text(block)
    settings = ZenohSettings(
        mode="client", connect=[endpoint], multicast_scouting=False, config_file=str(path)
    )
    return zenoh.open(settings.config())


def delivered(drone: zenoh.Session, supervisor: zenoh.Session) -> bool:
    got = Inbox()
    sub = drone.declare_subscriber(keys.cmd_vel_limited("d1"), got)
    try:
        return wait_for(
            lambda: (supervisor.put(keys.cmd_vel_limited("d1"), b"ok"), got.count(b"ok"))[1], 10
        )
    finally:
        sub.undeclare()


def router_tls(pki: Path) -> list[str]:
    files = {"--tls-ca": "ca.pem", "--tls-cert": "router.pem", "--tls-key": "router.key"}
    return [x for flag, name in files.items() for x in (flag, str(pki / name))]


def test_user_password_example(tmp_path: Path) -> None:
    fleet = tmp_path / "fleet.toml"
    fleet.write_text(FLEET)
    acl = write_acl(tmp_path, fleet)
    password_file = tmp_path / "c" / "drone-d1.password"
    assert password_file.read_text().endswith("\n")  # the newline the docs say to leave out
    block = example("usrpwd").replace(
        "the text of drone-d1.password", password_file.read_text().rstrip("\n")
    )
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    dictionary = str(tmp_path / "c" / "usrpwd.dictionary")
    router = start_router(tmp_path, endpoint, "--acl", str(acl), "--usrpwd-dictionary", dictionary)
    try:
        sup_pw = (tmp_path / "c" / "supervisor-sup-1.password").read_text().strip()
        with (
            drone_session(tmp_path, block, endpoint) as drone,
            zenoh.open(client(endpoint, "supervisor-sup-1", sup_pw)) as sup,
        ):
            assert delivered(drone, sup)
        with pytest.raises(zenoh.ZError):  # the newline kept: a wrong password
            kept = example("usrpwd").replace(
                "the text of drone-d1.password", password_file.read_text().replace("\n", "\\n")
            )
            drone_session(tmp_path, kept, endpoint).close()
    finally:
        assert router.stop() == 0


def test_tls_example(pki: Path, tmp_path: Path) -> None:
    block = example("tls").replace("/etc/fleetsafe/pki/", f"{pki}/")
    endpoint = f"tls/127.0.0.1:{free_port()}"
    router = start_router(tmp_path, endpoint, *router_tls(pki))
    try:
        with (
            drone_session(tmp_path, block, endpoint) as drone,
            zenoh.open(client(endpoint, tls=TlsFiles(pki / "ca.pem"))) as sup,
        ):
            assert delivered(drone, sup)
    finally:
        assert router.stop() == 0


def test_mutual_tls_example(pki: Path, tmp_path: Path) -> None:
    fleet = tmp_path / "fleet.toml"
    fleet.write_text(FLEET)
    assert cli(["acl", str(fleet), "--auth", "tls", "-o", str(tmp_path / "acl.json5")]) == 0
    block = example("mtls").replace("/etc/fleetsafe/pki/", f"{pki}/")
    endpoint = f"tls/127.0.0.1:{free_port()}"
    router = start_router(
        tmp_path, endpoint, *router_tls(pki), "--mtls", "--acl", str(tmp_path / "acl.json5")
    )
    sup_tls = TlsFiles(
        pki / "ca.pem", pki / "supervisor-sup-1.pem", pki / "supervisor-sup-1.key", mutual=True
    )
    try:
        with (
            drone_session(tmp_path, block, endpoint) as drone,
            zenoh.open(client(endpoint, tls=sup_tls)) as sup,
        ):
            assert delivered(drone, sup)
    finally:
        assert router.stop() == 0
