"""Verify a log's hash chain and checkpoints: an implementation independent of the recorder's.

Rules (see supervisor/recording/chain.py for the writer's side):
    h_0 = SHA-256("fleetsafe-chain-v1" | session_id | u32 file_seq | prev_file_final_hash)
    h_i = SHA-256(h_{i-1} | u32 seq | u16 len(topic) | u64 log_time | topic | u32 len | data)
A checkpoint record states (record_count, h_count) for the records before it, and optionally
an HMAC-SHA256 or an Ed25519 signature over them (supervisor/recording/signing.py; verified
here with the `cryptography` package against the keys given with --trust, never the key the
log carries). Every checkpoint must match; the MCAP sequence numbers must count 0, 1, 2, ...
in file order.
"""

from __future__ import annotations

import hashlib
import hmac
import struct
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey
from google.protobuf.message import DecodeError

from replay.reader import LogMessage

_TAG = b"fleetsafe-chain-v1"
_CKPT = b"fleetsafe-checkpoint-v1"
_ED25519 = b"fleetsafe-checkpoint-ed25519-v1"
_ED25519_HEAD = struct.Struct("<QBQI")  # record_count, final, dropped_total, file_seq


def key_fingerprint(public_raw: bytes) -> str:
    """The first 32 hex digits of the SHA-256 of a raw 32-byte Ed25519 public key."""
    return hashlib.sha256(public_raw).hexdigest()[:32]


@dataclass(frozen=True)
class VerifyKeys:
    """What the assessor verifies with: an HMAC key (`--key-file`) and trusted Ed25519 public
    keys (`--trust`, raw 32 bytes each)."""

    hmac: bytes | None = None
    trusted: tuple[bytes, ...] = ()

    @property
    def by_fingerprint(self) -> dict[str, bytes]:
        return {key_fingerprint(k): k for k in self.trusted}


_PREFIX_LEN = len("fleetsafe.log.")
_sha256 = hashlib.sha256


@dataclass
class FileChain:
    name: str
    records: int = 0
    checkpoints: int = 0
    verified_records: int = 0  # records covered by the last matching checkpoint
    final: bool = False  # a final checkpoint was met (closed or rotated cleanly)
    problems: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)  # worth knowing, not a broken chain
    signed: bool = False
    sequence_breaks: int = 0
    signatures_checked: int = 0
    dropped_total: int = 0  # the session's drop count at the file's last checkpoint
    session_id: str = ""
    hmac_signed: int = 0  # checkpoints with an HMAC
    # which Ed25519 key signed which checkpoints: [{fingerprint, first/last checkpoint,
    # from_record, to_record}] in file order, a new span at each change of key
    spans: list[dict[str, Any]] = field(default_factory=list)
    signature_problems: list[str] = field(default_factory=list)
    # the first record at which the chain is known broken, and the first record after the
    # last checkpoint that matched before it (the break lies in [after_record, broken_at])
    broken_at_record: int | None = None
    broken_after_record: int = 0


@dataclass
class ChainVerifier:
    key: VerifyKeys | bytes | None = None  # bytes: an HMAC key alone
    files: list[FileChain] = field(default_factory=list)
    _head: bytes = b""
    _count: int = 0
    _last_final: bytes | None = None
    _started: bool = False
    _links: dict[str, tuple[struct.Struct, int, bytes]] = field(default_factory=dict)
    _fast: dict[str, tuple[tuple[struct.Struct, int, bytes], str]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        keys = self.key if isinstance(self.key, VerifyKeys) else VerifyKeys(self.key)
        self.hmac_key = keys.hmac
        self.trusted = keys.by_fingerprint  # fingerprint -> raw public key
        self._public: dict[str, Ed25519PublicKey] = {}

    def __getstate__(self) -> dict[str, Any]:
        """Pickled (from the audit's second process) without the per-topic structs."""
        self._sync()
        return {**self.__dict__, "_links": {}, "_fast": {}, "_public": {}}

    def start_file(self, name: str) -> None:
        self._sync()
        if self.files and self._started:
            self._last_final = self._head if self.files[-1].final else None
        self.files.append(FileChain(name))
        self._started = False

    def _sync(self) -> None:
        """The current file's record count (kept in `_count` while feeding)."""
        if self.files and self._started:
            self.files[-1].records = self._count

    def _fail(self, msg: str, at_record: int | None = None) -> None:
        f = self.files[-1]
        if f.broken_at_record is None:
            f.broken_at_record = self._count if at_record is None else at_record
            f.broken_after_record = f.verified_records
        if len(f.problems) < 20:
            f.problems.append(msg)

    def feed(self, msg: LogMessage, decoded: Any) -> None:
        """One record, with its decoded message (used for sessions and checkpoints)."""
        self.feed_chunk([msg], lambda _m: decoded)

    def feed_chunk(self, msgs: list[LogMessage], decode: Callable[[LogMessage], Any]) -> None:
        """Records in file order; `decode` gives a record's message, asked for sessions and
        checkpoints only. A record in sequence on a topic already met takes the short way."""
        fast, count, head, started = self._fast, self._count, self._head, self._started
        join = b"".join
        for msg in msgs:
            topic, schema, log_time, seq, data = msg
            hit = fast.get(topic)  # None: a checkpoint's topic, or not met yet
            if hit is None or hit[1] != schema or seq != count or not started:
                self._count, self._head = count, head
                self._feed_slow(msg, decode)
                count, head, started = self._count, self._head, self._started
                continue
            link = hit[0]
            packed = link[0].pack(seq, link[1], log_time, link[2], len(data))
            head = _sha256(join((head, packed, data))).digest()
            count += 1
        self._count, self._head = count, head

    def _link(self, topic: str) -> tuple[struct.Struct, int, bytes]:
        """u32 seq | u16 len(topic) | u64 log_time | topic | u32 len, as one struct per topic."""
        t = topic.encode()
        link = self._links[topic] = (struct.Struct(f"<IHQ{len(t)}sI"), len(t), t)
        return link

    def _learn(self, msg: LogMessage) -> None:
        """`feed` takes a topic's later records of the same schema the short way, once one of
        them was in sequence and not a checkpoint."""
        if not msg.schema.endswith("Checkpoint"):
            link = self._links.get(msg.topic) or self._link(msg.topic)
            self._fast[msg.topic] = (link, msg.schema)

    def _feed_slow(self, msg: LogMessage, decode: Callable[[LogMessage], Any]) -> None:
        """A file's first record, a checkpoint, or a record out of sequence."""
        f = self.files[-1]
        short = msg.schema[_PREFIX_LEN:]
        if not self._started:
            if short != "Session":
                self._fail("the file does not start with a Session record")
                return
            try:
                s = decode(msg)
            except DecodeError as exc:
                self._fail(f"the file's Session record does not decode: {exc}")
                return
            if s.file_seq > 0 and self._last_final is not None:
                if s.prev_chain_sha256 != self._last_final:
                    self._fail("prev_chain_sha256 does not continue the previous file's chain")
            elif s.file_seq > 0:
                f.notes.append(
                    f"file {s.file_seq} of its session: its link to the previous "
                    "file was not checked (audit the files together)"
                )
            f.session_id = s.session_id
            seed = _TAG + s.session_id.encode() + struct.pack("<I", s.file_seq)
            self._head = hashlib.sha256(seed + s.prev_chain_sha256).digest()
            self._count = 0
            self._started = True
        if msg.sequence != self._count:
            f.sequence_breaks += 1
            if f.sequence_breaks == 1:
                self._fail(
                    f"chain broken at record {self._count} ({msg.topic}): it has sequence "
                    f"{msg.sequence}, so records were deleted, added or reordered"
                )
        if short == "Checkpoint":
            try:
                self._checkpoint(f, decode(msg))
            except DecodeError as exc:
                self._fail(f"checkpoint at record {self._count} does not decode: {exc}")
        link = self._links.get(msg.topic) or self._link(msg.topic)
        packed = link[0].pack(msg.sequence, link[1], msg.log_time_ns, link[2], len(msg.data))
        self._head = _sha256(b"".join((self._head, packed, msg.data))).digest()
        self._count += 1
        f.records = self._count
        self._learn(msg)

    def _checkpoint(self, f: FileChain, c: Any) -> None:
        f.checkpoints += 1
        f.dropped_total = max(f.dropped_total, c.dropped_total)
        if c.record_count != self._count or c.chain_sha256 != self._head:
            self._fail(
                f"chain broken at record {self._count}: checkpoint {f.checkpoints} does not "
                f"match the records {f.verified_records}-{self._count - 1} before it, so one of "
                "them (or the checkpoint) was edited, deleted or reordered"
            )
            return
        if not self._signature(f, c):
            return
        if not f.problems and not f.signature_problems:
            f.verified_records = self._count + 1  # the records and this checkpoint
        f.final = bool(c.final)

    def _sig_fail(self, f: FileChain, msg: str) -> bool:
        if len(f.signature_problems) < 20:
            f.signature_problems.append(msg)
        return False

    def _signature(self, f: FileChain, c: Any) -> bool:
        """Check a matching checkpoint's signature; False (and a problem) when it fails."""
        k = f.checkpoints
        if c.hmac_sha256:
            f.signed = True
            f.hmac_signed += 1
            if self.hmac_key is not None:
                m = _CKPT + struct.pack("<Q?", c.record_count, c.final) + c.chain_sha256
                want = hmac.new(self.hmac_key, m, hashlib.sha256).digest()
                if not hmac.compare_digest(want, c.hmac_sha256):
                    return self._sig_fail(f, f"checkpoint {k}: HMAC does not verify")
                f.signatures_checked += 1
            elif self.trusted:
                return self._sig_fail(f, f"checkpoint {k} has an HMAC, not an Ed25519 signature")
            return True
        signature = getattr(c, "ed25519_signature", b"")  # absent from logs before 17 Dec
        if signature:
            f.signed = True
            fp = c.signer_fingerprint
            last = f.spans[-1] if f.spans else None
            if last is None or last["fingerprint"] != fp:
                start = last["to_record"] if last is not None else 0
                last = {"fingerprint": fp, "first_checkpoint": k, "from_record": start}
                f.spans.append(last)
            last["last_checkpoint"], last["to_record"] = k, self._count + 1
            if not self.trusted:
                if self.hmac_key is not None:
                    return self._sig_fail(f, f"checkpoint {k} is Ed25519-signed, not HMAC")
                return True
            raw = self.trusted.get(fp)
            if raw is None:
                return self._sig_fail(
                    f, f"checkpoint {k} is signed by {fp}, which is not a trusted key"
                )
            pub = self._public.get(fp) or self._public.setdefault(
                fp, Ed25519PublicKey.from_public_bytes(raw)
            )
            head = _ED25519_HEAD.pack(c.record_count, int(c.final), c.dropped_total, c.file_seq)
            try:
                pub.verify(signature, _ED25519 + head + c.chain_sha256)
            except InvalidSignature:
                return self._sig_fail(f, f"checkpoint {k}: the Ed25519 signature by {fp} "
                                         "does not verify")  # fmt: skip
            f.signatures_checked += 1
            return True
        if self.hmac_key is not None or self.trusted:
            return self._sig_fail(f, f"checkpoint {k} is unsigned but a key was given")
        return True

    def signature_words(self, f: FileChain) -> str:
        """What the file's checkpoints are signed with, and whether that was verified."""
        if f.spans:
            who = ", ".join(
                f"{s['fingerprint']} (records {s['from_record']}-{s['to_record'] - 1})"
                if len(f.spans) > 1
                else s["fingerprint"]
                for s in f.spans
            )
            if not self.trusted:
                return f"signed by {who}, NOT verified (no --trust key given)"
            if f.signature_problems:
                return f"signed by {who}, signature problems"
            return f"signed by {who}, {f.signatures_checked} signatures verified"
        if f.hmac_signed:
            done = (
                f"{f.signatures_checked} verified" if self.hmac_key is not None
                else "NOT verified (no --key-file given)"
            )  # fmt: skip
            return f"HMAC (verifier holds the secret), {done}"
        return "chain only, unsigned"

    @property
    def ok(self) -> bool:
        """No file's chain is broken and no signature failed. A file cut before its first
        checkpoint is not broken, only unverified (the audit WARNs on the cut); a file with no
        record is not a log."""
        self._sync()
        read = [f for f in self.files if f.records or f.problems]
        return bool(read) and all(not f.problems and not f.signature_problems for f in read)

    def _dropped_in(self) -> dict[int, int]:
        """Each file's share of its session's drops: a checkpoint counts the session's drops
        so far, so a file's share is its count less the count of the session's file before
        it (summed over files, the drops of every session once; audited alone, a later file
        of a session shows the session's count up to its end)."""
        so_far: dict[str, int] = {}
        out = {}
        for i, f in enumerate(self.files):
            before = so_far.get(f.session_id, 0)
            out[i] = max(0, f.dropped_total - before)
            so_far[f.session_id] = max(before, f.dropped_total)
        return out

    def verdict(self) -> dict[str, Any]:
        self._sync()
        dropped_in = self._dropped_in()
        return {
            "ok": self.ok,
            "files": [
                {
                    "file": f.name,
                    "records": f.records,
                    "checkpoints": f.checkpoints,
                    "verified_records": f.verified_records,
                    "unverified_tail_records": f.records - f.verified_records,
                    "closed_cleanly": f.final,
                    "signed": f.signed,
                    "signatures_verified": f.signatures_checked,
                    "signature": self.signature_words(f),
                    "signed_spans": f.spans,
                    "signature_problems": f.signature_problems,
                    "dropped_by_recorder": dropped_in[i],
                    "dropped_in_session": f.dropped_total,
                    "problems": f.problems,
                    "broken_at_record": f.broken_at_record,
                    "broken_after_record": f.broken_after_record
                    if f.broken_at_record is not None
                    else None,
                    "sequence_breaks": f.sequence_breaks,
                    "notes": f.notes,
                }
                for i, f in enumerate(self.files)
                if f.records or f.problems
            ],
        }
