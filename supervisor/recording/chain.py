"""The tamper-evident hash chain over a log's records, and checkpoint signing.

    h_0 = SHA-256("fleetsafe-chain-v1" | session_id | file_seq | prev_file_final_hash)
    h_i = SHA-256(h_{i-1} | u32 seq | u16 len(topic) | u64 log_time_ns | topic | u32 len | data)

for every message record in write order (seq is the record's MCAP sequence number, which is
also its index in the chain). A checkpoint record carries (record_count, h_count) and is itself
chained, so removing, reordering or editing any record, checkpoints included, breaks every
checkpoint after it. Without a key the chain catches accidents and naive edits; with a key a
forger must also hold it to rewrite checkpoints: an Ed25519 private key (signing.py; the
verifier holds only the public key) or an HMAC-SHA256 key (here; the verifier holds the same
secret). docs/recording.md ("Verifying a log without fleetsafe") states the exact layout.
"""

from __future__ import annotations

import hashlib
import hmac
import struct

GENESIS_TAG = b"fleetsafe-chain-v1"
CHECKPOINT_TAG = b"fleetsafe-checkpoint-v1"
_U32 = struct.Struct("<I")
_U64 = 0xFFFFFFFFFFFFFFFF
_sha256 = hashlib.sha256
_LINK = struct.Struct("<IHQ")  # seq, topic length, log time; then topic, data length, data


def genesis(session_id: str, file_seq: int, prev_hash: bytes) -> bytes:
    return hashlib.sha256(
        GENESIS_TAG + session_id.encode() + _U32.pack(file_seq) + prev_hash
    ).digest()


def link(prev: bytes, seq: int, topic: str, log_time_ns: int, data: bytes) -> bytes:
    t = topic.encode()
    h = hashlib.sha256(prev)
    h.update(_LINK.pack(seq, len(t), log_time_ns & _U64))
    h.update(t)
    h.update(_U32.pack(len(data)))
    h.update(data)
    return h.digest()


class TopicLink:
    """A topic's part of every link on it, prepared once per topic: its UTF-8 bytes and one
    struct packing (seq, topic length, log time, topic, data length), so a link is one
    `struct.pack` and one `sha256` call over the joined bytes (`HashChain.add_on`) instead of
    a `topic.encode()`, two packs and five hashlib calls. Same bytes hashed, same head.

    What it pays for (`python -m supervisor.recording.bench_writer --batch 100`, 500 drones):
    a link 1.08 -> 0.88 µs (timeit, a command record's 90 bytes, `link` against `add_on`),
    part of what `LogWriter.write` saves (figures there)."""

    __slots__ = ("data", "size", "struct", "topic")

    def __init__(self, topic: str) -> None:
        self.topic = topic
        self.data = topic.encode()
        self.size = len(self.data)
        self.struct = struct.Struct(f"<IHQ{self.size}sI")


def checkpoint_mac(key: bytes, record_count: int, chain_hash: bytes, final: bool) -> bytes:
    msg = CHECKPOINT_TAG + struct.pack("<Q?", record_count, final) + chain_hash
    return hmac.new(key, msg, hashlib.sha256).digest()


class HashChain:
    """The running hash of one file's records."""

    def __init__(self, start: bytes) -> None:
        self.head = start
        self.count = 0

    def add_on(self, topic: TopicLink, log_time_ns: int, data: bytes) -> int:
        """Chain one record on `topic` (its part prepared, `TopicLink`); returns its sequence
        number. The link is `link(head, seq, topic, log_time_ns, data)`, computed in one call."""
        seq = self.count
        t = topic.struct.pack(seq, topic.size, log_time_ns & _U64, topic.data, len(data))
        self.head = _sha256(self.head + t + data).digest()
        self.count = seq + 1
        return seq
