"""A verifier written from docs/recording.md ("Verifying a log without fleetsafe") alone: only
mcap, mcap_protobuf, hashlib, hmac and cryptography. It accepts a signed rotated set, and
finds a changed record and a forged checkpoint field."""

from __future__ import annotations

import hashlib
import struct
from pathlib import Path

import pytest
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def verify(files: list[Path], public_pem: bytes) -> tuple[int, str]:
    """(checkpoints verified, "ok" or the first problem)."""
    pub = serialization.load_pem_public_key(public_pem)
    assert isinstance(pub, Ed25519PublicKey)
    raw = pub.public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw)
    fp = hashlib.sha256(raw).hexdigest()[:32]
    verified, prev_head = 0, b""
    for n, path in enumerate(files):
        with open(path, "rb") as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            msgs = list(reader.iter_decoded_messages(log_time_order=False))
        head = b""
        for i, (_schema, channel, msg, m) in enumerate(msgs):
            topic = channel.topic.encode()
            if i == 0:
                if channel.topic != "/fleetsafe/session" or m.file_seq != n:
                    return verified, f"{path.name}: does not start with its Session"
                if m.prev_chain_sha256 != prev_head:
                    return verified, f"{path.name}: does not continue the previous file"
                seed = b"fleetsafe-chain-v1" + m.session_id.encode() + struct.pack("<I", n)
                head = hashlib.sha256(seed + m.prev_chain_sha256).digest()
            if msg.sequence != i:
                return verified, f"{path.name}: sequence break at record {i}"
            if channel.topic == "/fleetsafe/checkpoint":
                if m.record_count != i or m.chain_sha256 != head:
                    return verified, f"{path.name}: chain broken at record {i}"
                if m.signer_fingerprint != fp:
                    return verified, f"{path.name}: checkpoint signed by another key"
                signed = b"fleetsafe-checkpoint-ed25519-v1" + struct.pack(
                    "<QBQI", m.record_count, int(m.final), m.dropped_total, m.file_seq
                )
                try:
                    pub.verify(m.ed25519_signature, signed + m.chain_sha256)
                except InvalidSignature:
                    return verified, f"{path.name}: bad signature at record {i}"
                verified += 1
            link = struct.pack("<IHQ", msg.sequence, len(topic), msg.log_time)
            head = hashlib.sha256(
                head + link + topic + struct.pack("<I", len(msg.data)) + msg.data
            ).digest()
        prev_head = head
    return verified, "ok"


@pytest.fixture(scope="module")
def signed_set(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[Path], bytes]:
    from replay.scenario import ScenarioSpec, record_rotated
    from supervisor.recording.signing import new_key_pair
    from tests.replay.conftest import START_NS

    tmp = tmp_path_factory.mktemp("third")
    new_key_pair(tmp / "k")
    files = record_rotated(
        tmp / "logs", ScenarioSpec(n_drones=2), 3.0, START_NS, 1.0, signing_key_file=tmp / "k"
    )
    return files, (tmp / "k.pub").read_bytes()


def test_a_signed_rotated_set_verifies(signed_set: tuple[list[Path], bytes]) -> None:
    files, pem = signed_set
    assert len(files) >= 3
    n, why = verify(files, pem)
    assert why == "ok" and n >= 6


def test_a_changed_record_or_forged_checkpoint_is_found(
    signed_set: tuple[list[Path], bytes], tmp_path: Path
) -> None:
    from supervisor.recording import schemas
    from tests.replay.tamper import rewrite, topic_index

    files, pem = signed_set
    edited = tmp_path / files[1].name
    k = topic_index(files[1], "/drone/d00/pose", 5)
    rewrite(files[1], edited, lambda i, t, d: d[:-1] + bytes([d[-1] ^ 1]) if i == k else d)
    assert "chain broken" in verify([files[0], edited, *files[2:]], pem)[1]

    def forge(i: int, t: str, d: bytes) -> bytes:
        if t != "/fleetsafe/checkpoint":
            return d
        m = schemas.CheckpointMsg.FromString(d)
        m.dropped_total += 1
        return bytes(m.SerializeToString())

    forged = tmp_path / "forged.mcap"
    rewrite(files[0], forged, forge)
    assert verify([forged], pem)[1].startswith("forged.mcap: ")  # broken or bad signature
