"""Ed25519 checkpoint signatures: a signed log verifies with the right public key, fails with
another, fails with one byte changed in a checkpoint or a record, and a log signed across a key
rotation verifies with both keys trusted (and says which key signed which span)."""

from __future__ import annotations

import io
import stat
from contextlib import redirect_stdout
from pathlib import Path

import pytest

from replay.audit.cli import read_public_key
from replay.audit.run import AuditOptions, audit_logs
from replay.scenario import ScenarioSpec, SyntheticFleet
from supervisor.cli import main
from supervisor.recording.config import RecorderConfig
from supervisor.recording.signing import load_private_key
from supervisor.recording.writer import LogWriter
from tests.replay.conftest import START_NS
from tests.replay.tamper import rewrite, topic_index

PERIOD_NS = 20_000_000


def _keys(tmp: Path, name: str) -> tuple[Path, bytes]:
    out = io.StringIO()
    with redirect_stdout(out):
        assert main(["keys", "new", str(tmp / name)]) == 0
    assert "fingerprint:" in out.getvalue()
    return tmp / name, read_public_key(str(tmp / f"{name}.pub"))


def _record(tmp: Path, key: Path, rotate_to: Path | None = None, seconds: float = 2.0) -> Path:
    """A signed log; with `rotate_to`, the signing key changes half-way (one file)."""
    from supervisor.recording import encoding

    fleet = SyntheticFleet(ScenarioSpec(n_drones=2, faults=False), START_NS)
    config = RecorderConfig(directory=tmp / "logs", signing_key_file=key)
    w = LogWriter(config, fleet.session_info(), "signed", START_NS, config.load_signing_key())
    w.open_next(START_NS)

    class _Sink:
        def on_input(self, kind: str, key: str, recv_ns: int, value: object) -> None:
            if kind == "pose":
                w.write(encoding.encode_pose(value, recv_ns, key))  # type: ignore[arg-type]
            elif kind == "cmd_vel":
                w.write(encoding.encode_command(value, recv_ns, key))  # type: ignore[arg-type]
            elif kind == "detections":
                w.write(encoding.encode_detections(value, recv_ns, key))  # type: ignore[arg-type]

        def on_decisions(self, batch: object, rows: object, reasons: object = None) -> None:
            self.seq = getattr(self, "seq", 0) + 1
            for rec in encoding.encode_decisions(batch, list(rows), self.seq, {"d00": 0, "d01": 1}):  # type: ignore[arg-type]
                w.write(rec)

    sink = _Sink()
    ticks = round(seconds * 50)
    for k in range(ticks):
        now = START_NS + k * PERIOD_NS
        fleet.step(sink, now)  # type: ignore[arg-type]
        if k % 25 == 24:
            w.flush(now, 0)
        if rotate_to is not None and k == ticks // 2:
            w.rotate_signing_key(load_private_key(rotate_to), now, 0)
    w.close(START_NS + ticks * PERIOD_NS, 0)
    (path,) = w.files
    return path


@pytest.fixture(scope="module")
def signed(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, bytes, bytes]:
    tmp = tmp_path_factory.mktemp("signed")
    key, pub = _keys(tmp, "recorder.key")
    _other, other_pub = _keys(tmp, "other.key")
    return _record(tmp, key), key, pub, other_pub


def test_keys_new_writes_a_mode_600_private_key(tmp_path: Path) -> None:
    key, pub = _keys(tmp_path, "k")
    assert stat.S_IMODE(key.stat().st_mode) == 0o600 and len(pub) == 32
    with redirect_stdout(io.StringIO()):
        assert main(["keys", "new", str(key)]) == 2  # never overwritten


def test_signed_log_verifies_with_its_public_key(signed: tuple[Path, Path, bytes, bytes]) -> None:
    log, _key, pub, _other = signed
    from supervisor.recording.signing import fingerprint

    r = audit_logs([log], AuditOptions(trusted=(pub,)))
    (c,) = r.report["hash_chain"]["files"]
    assert r.verdict == "PASS", r.reasons
    assert c["signature"].startswith(f"signed by {fingerprint(pub)}, ")
    assert c["signatures_verified"] == c["checkpoints"] > 3
    assert c["verified_records"] == c["records"]
    assert r.report["session"] is not None
    unsigned_view = audit_logs([log]).report["hash_chain"]["files"][0]["signature"]
    assert unsigned_view == f"signed by {fingerprint(pub)}, NOT verified (no --trust key given)"


def test_signed_log_fails_with_another_key(signed: tuple[Path, Path, bytes, bytes]) -> None:
    log, _key, _pub, other = signed
    r = audit_logs([log], AuditOptions(trusted=(other,)))
    assert r.verdict == "FAIL"
    assert any("which is not a trusted key" in x for x in r.reasons)


@pytest.mark.parametrize("where", ["checkpoint", "record"])
def test_one_byte_changed_fails(
    signed: tuple[Path, Path, bytes, bytes], tmp_path: Path, where: str
) -> None:
    log, _key, pub, _other = signed
    topic = "/fleetsafe/checkpoint" if where == "checkpoint" else "/drone/d01/pose"
    k = topic_index(log, topic, 3)
    out = tmp_path / "changed.mcap"
    rewrite(log, out, lambda i, t, d: d[:-1] + bytes([d[-1] ^ 0x40]) if i == k else d)
    r = audit_logs([out], AuditOptions(trusted=(pub,)))
    assert r.verdict == "FAIL", r.reasons
    (c,) = r.report["hash_chain"]["files"]
    assert c["broken_at_record"] is not None or c["signature_problems"]


def test_changed_signature_field_fails(
    signed: tuple[Path, Path, bytes, bytes], tmp_path: Path
) -> None:
    """The last checkpoint's own fields are covered only by its signature: change them."""
    from supervisor.recording import schemas

    log, _key, pub, _other = signed
    last = topic_index(log, "/fleetsafe/checkpoint", 0)
    n = 0
    while True:
        try:
            last = topic_index(log, "/fleetsafe/checkpoint", n + 1)
            n += 1
        except LookupError:
            break

    def forge(i: int, t: str, d: bytes) -> bytes:
        if i != last:
            return d
        m = schemas.CheckpointMsg.FromString(d)
        m.dropped_total = 0 if m.dropped_total else 7
        return bytes(m.SerializeToString())

    out = tmp_path / "forged.mcap"
    rewrite(log, out, forge)
    r = audit_logs([out], AuditOptions(trusted=(pub,)))
    assert r.verdict == "FAIL"
    assert any("Ed25519 signature" in x and "does not verify" in x for x in r.reasons)


def test_log_signed_across_a_key_rotation_verifies_with_both_keys(tmp_path: Path) -> None:
    from supervisor.recording.signing import fingerprint

    old, old_pub = _keys(tmp_path, "old.key")
    new, new_pub = _keys(tmp_path, "new.key")
    log = _record(tmp_path, old, rotate_to=new, seconds=3.0)
    both = audit_logs([log], AuditOptions(trusted=(old_pub, new_pub)))
    assert both.verdict == "PASS", both.reasons
    (c,) = both.report["hash_chain"]["files"]
    spans = c["signed_spans"]
    assert [s["fingerprint"] for s in spans] == [fingerprint(old_pub), fingerprint(new_pub)]
    assert spans[0]["to_record"] == spans[1]["from_record"]
    assert spans[1]["to_record"] == c["records"]
    only_old = audit_logs([log], AuditOptions(trusted=(old_pub,)))
    assert only_old.verdict == "FAIL"
    code_out = io.StringIO()
    with redirect_stdout(code_out):
        code = main(["audit", str(log), "--progress", "off", "--trust",
                     str(tmp_path / "old.key.pub"), str(tmp_path / "new.key.pub")])  # fmt: skip
    assert code == 0, code_out.getvalue()
    assert f"signed by {fingerprint(old_pub)} (records 0-" in code_out.getvalue()


def test_unsigned_log_says_chain_only(small_log: Path) -> None:
    r = audit_logs([small_log])
    (c,) = r.report["hash_chain"]["files"]
    assert c["signature"] == "chain only, unsigned"
