"""The audit's chain verifier (replay/audit/chain_check.py) on logs built record by record here,
with the hashes computed in this file from the rules of docs/recording.md (not with the
recorder's code): what it reports, and where, for each way a log can be wrong.

Found by mutation testing (docs/mutation.md, "the stop envelope, the audit and the remaining
core modules"): each test fails on mutants of chain_check.py that the recorded-log tests let
through.
"""

from __future__ import annotations

import hashlib
import hmac
import pickle
import struct
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey
from google.protobuf.message import DecodeError

from replay.audit.chain_check import ChainVerifier, VerifyKeys
from replay.reader import LogMessage

TAG = b"fleetsafe-chain-v1"
SESSION = "fleetsafe.log.Session"
CHECKPOINT = "fleetsafe.log.Checkpoint"
POSE = "fleetsafe.log.Pose"


def raw_public(key: Ed25519PrivateKey) -> bytes:
    return key.public_key().public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw)


def fingerprint(key: Ed25519PrivateKey) -> str:
    return hashlib.sha256(raw_public(key)).hexdigest()[:32]


def link(head: bytes, seq: int, topic: str, log_time_ns: int, data: bytes) -> bytes:
    t = topic.encode()
    return hashlib.sha256(
        head + struct.pack("<IHQ", seq, len(t), log_time_ns) + t
        + struct.pack("<I", len(data)) + data
    ).digest()  # fmt: skip


@dataclass
class Log:
    """One file: a Session, then records and checkpoints, chained as the writer chains them."""

    session_id: str = "sess"
    file_seq: int = 0
    prev: bytes = b""
    msgs: list[LogMessage] = field(default_factory=list)
    decoded: dict[bytes, Any] = field(default_factory=dict)
    head: bytes = b""
    skipped: int = 0  # sequence numbers left out (a record deleted before the chain was made)

    def __post_init__(self) -> None:
        self.head = hashlib.sha256(
            TAG + self.session_id.encode() + struct.pack("<I", self.file_seq) + self.prev
        ).digest()
        s = SimpleNamespace(
            session_id=self.session_id, file_seq=self.file_seq, prev_chain_sha256=self.prev
        )
        self._add("/fleetsafe/session", SESSION, s)

    def _add(self, topic: str, schema: str, obj: Any = None) -> LogMessage:
        n = len(self.msgs) + self.skipped
        data = f"{self.session_id}/{self.file_seq}/{n}".encode()
        msg = LogMessage(topic, schema, 1_000 + n, n, data)
        if obj is not None:
            self.decoded[data] = obj
        self.msgs.append(msg)
        self.head = link(self.head, n, topic, msg.log_time_ns, data)
        return msg

    def poses(self, k: int) -> Log:
        for _ in range(k):
            self._add("/drone/d0/pose", POSE)
        return self

    def gap(self) -> Log:
        self.skipped += 1
        return self

    def checkpoint(
        self, final: bool = False, dropped: int = 0, hmac_key: bytes | None = None,
        ed25519: Ed25519PrivateKey | None = None,
    ) -> Log:  # fmt: skip
        n, mac, sig, fp = len(self.msgs), b"", b"", ""
        if hmac_key is not None:
            m = b"fleetsafe-checkpoint-v1" + struct.pack("<Q?", n, final) + self.head
            mac = hmac.new(hmac_key, m, hashlib.sha256).digest()
        if ed25519 is not None:
            head = struct.pack("<QBQI", n, int(final), dropped, self.file_seq)
            sig = ed25519.sign(b"fleetsafe-checkpoint-ed25519-v1" + head + self.head)
            fp = fingerprint(ed25519)
        c = SimpleNamespace(
            record_count=n, chain_sha256=self.head, hmac_sha256=mac, ed25519_signature=sig,
            signer_fingerprint=fp, final=final, dropped_total=dropped, file_seq=self.file_seq,
        )  # fmt: skip
        self._add("/fleetsafe/checkpoint", CHECKPOINT, c)
        return self

    def decode(self, msg: LogMessage) -> Any:
        return self.decoded[msg.data]


def verify(
    *logs: Log, msgs: list[list[LogMessage]] | None = None, key: VerifyKeys | bytes | None = None
) -> ChainVerifier:
    v = ChainVerifier(key)
    decoded = {k: o for log in logs for k, o in log.decoded.items()}

    def decode(m: LogMessage) -> Any:
        obj = decoded[m.data]
        if isinstance(obj, Exception):
            raise obj
        return obj

    for i, log in enumerate(logs):
        v.start_file(f"f{i}.mcap")
        v.feed_chunk(msgs[i] if msgs else log.msgs, decode)
    return v


def files(v: ChainVerifier) -> list[dict[str, Any]]:
    out: list[dict[str, Any]] = v.verdict()["files"]
    return out


def test_a_well_formed_file_verifies_to_its_last_record() -> None:
    log = Log().poses(3).checkpoint().poses(2).checkpoint(final=True)
    v = verify(log)
    (f,) = files(v)
    assert v.ok and f["problems"] == [] and f["verified_records"] == 8 and f["closed_cleanly"]
    assert f["unverified_tail_records"] == 0 and f["broken_at_record"] is None
    assert f["broken_after_record"] is None  # reported only for a broken chain


def test_a_file_that_does_not_start_with_its_session_is_broken_at_record_0() -> None:
    log = Log().poses(2).checkpoint(final=True)
    v = verify(log, msgs=[log.msgs[1:]])
    (f,) = files(v)
    assert not v.ok
    assert f["problems"][0] == "the file does not start with a Session record"
    assert f["broken_at_record"] == 0


def test_a_session_record_that_does_not_decode_breaks_the_chain() -> None:
    log = Log().poses(2).checkpoint(final=True)
    log.decoded[log.msgs[0].data] = DecodeError("truncated")
    v = verify(log)
    (f,) = files(v)
    assert not v.ok
    assert f["problems"][0] == "the file's Session record does not decode: truncated"


def test_two_sessions_audited_together_are_not_linked() -> None:
    """The first file of a session (file_seq 0) continues no earlier file, even after a file of
    another session that closed cleanly."""
    a = Log("a").poses(2).checkpoint(final=True)
    b = Log("b").poses(2).checkpoint(final=True)
    v = verify(a, b)
    assert v.ok and [f["problems"] for f in files(v)] == [[], []]


def test_a_rotated_file_links_to_the_final_hash_of_the_one_before() -> None:
    a = Log("s", 0).poses(2).checkpoint(final=True)
    good = Log("s", 1, prev=a.head).poses(1).checkpoint(final=True)
    assert verify(a, good).ok
    bad = Log("s", 1, prev=bytes(32)).poses(1).checkpoint(final=True)
    v = verify(a, bad)
    assert not v.ok
    assert files(v)[1]["problems"] == [
        "prev_chain_sha256 does not continue the previous file's chain"
    ]


def test_a_later_file_audited_alone_says_its_link_was_not_checked() -> None:
    for file_seq in (1, 2):
        v = verify(Log("s", file_seq, prev=bytes(32)).poses(1).checkpoint(final=True))
        (f,) = files(v)
        assert v.ok and f["notes"] == [
            f"file {file_seq} of its session: its link to the previous file was not checked "
            "(audit the files together)"
        ]
    (f,) = files(verify(Log("s", 0).poses(1).checkpoint(final=True)))
    assert f["notes"] == []


def edited(log: Log, index: int) -> list[LogMessage]:
    """The file's records with record `index`'s data changed (its place and sequence kept)."""
    msgs = list(log.msgs)
    msgs[index] = msgs[index]._replace(data=msgs[index].data + b"!")
    return msgs


def test_an_edited_record_is_reported_at_the_checkpoint_that_covers_it() -> None:
    log = Log().poses(3).checkpoint().poses(3).checkpoint().poses(1).checkpoint(final=True)
    v = verify(log, msgs=[edited(log, 6)])  # the second pose after the first checkpoint
    (f,) = files(v)
    assert not v.ok
    assert f["problems"][0] == (
        "chain broken at record 8: checkpoint 2 does not match the records 5-7 before it, so "
        "one of them (or the checkpoint) was edited, deleted or reordered"
    )
    assert (f["broken_at_record"], f["broken_after_record"]) == (8, 5)
    assert f["verified_records"] == 5  # the first checkpoint and the records before it


def test_nothing_after_a_break_counts_as_verified_even_under_a_matching_checkpoint() -> None:
    """A forger who deletes a record and rebuilds the chain over what is left makes the next
    checkpoint match; the sequence numbers still show the gap, and nothing from there on is
    verified."""
    log = Log().poses(2).gap().poses(2).checkpoint().poses(1).checkpoint(final=True)
    v = verify(log)
    (f,) = files(v)
    assert not v.ok and f["sequence_breaks"] == 5  # every record after the gap; one reported
    assert f["problems"] == [
        "chain broken at record 3 (/drone/d0/pose): it has sequence 4, so records were "
        "deleted, added or reordered"
    ]
    assert f["verified_records"] == 0 and f["unverified_tail_records"] == 8
    assert (f["broken_at_record"], f["broken_after_record"]) == (3, 0)


def test_a_second_file_without_its_session_is_refused_whatever_its_sequence_numbers() -> None:
    """The check that a file starts with its Session is made for every file, also when the
    file's first record happens to continue the previous file's count on a topic already met."""
    a = Log("s", 0).poses(2).checkpoint(final=True)
    b = Log("s", 1, prev=a.head).poses(3)
    headless = [m._replace(sequence=len(a.msgs) + i) for i, m in enumerate(b.msgs[1:])]
    v = verify(a, b, msgs=[a.msgs, headless])
    assert not v.ok
    assert files(v)[1]["problems"][0] == "the file does not start with a Session record"


def test_the_successor_of_a_cut_file_is_not_held_to_a_hash_the_writer_never_committed_to() -> None:
    a = Log("s", 0).poses(2).checkpoint().poses(2)  # cut: no final checkpoint, a tail of 2
    at_checkpoint = a.msgs[3]  # the successor continues from what the writer last committed
    b = Log("s", 1, prev=hashlib.sha256(at_checkpoint.data).digest()).poses(1).checkpoint(True)
    v = verify(a, b)
    assert v.ok
    assert files(v)[1]["problems"] == [] and "was not checked" in files(v)[1]["notes"][0]


def test_a_file_that_never_started_does_not_reset_the_link_to_the_last_one_that_did() -> None:
    """After a file without its Session, the next file is checked against the last file that
    closed: a forged successor does not escape the link check behind a junk file."""
    a = Log("s", 0).poses(2).checkpoint(final=True)
    junk = Log("s", 1, prev=a.head).poses(2)
    forged = Log("s", 2, prev=bytes(32)).poses(1).checkpoint(final=True)
    v = verify(a, junk, forged, msgs=[a.msgs, junk.msgs[1:], forged.msgs])
    assert not v.ok
    assert files(v)[1]["records"] == 0  # none of its records was chained, none is counted
    assert files(v)[2]["problems"] == [
        "prev_chain_sha256 does not continue the previous file's chain"
    ]


def test_at_most_20_problems_are_listed_per_file() -> None:
    log = Log().poses(1)
    for _ in range(25):
        log.checkpoint().poses(1)
    msgs = [m._replace(data=m.data + b"!") if m.schema == POSE else m for m in log.msgs]
    (f,) = files(verify(log, msgs=[msgs]))
    assert len(f["problems"]) == 20 and f["checkpoints"] == 25


HMAC_KEY = b"k" * 32


def hmac_log(key: bytes = HMAC_KEY) -> Log:
    return Log().poses(2).checkpoint(hmac_key=key).poses(2).checkpoint(True, hmac_key=key)


def test_hmac_checkpoints_verify_with_the_key_and_say_so() -> None:
    v = verify(hmac_log(), key=HMAC_KEY)
    (f,) = files(v)
    assert v.ok and f["signed"] is True and f["signatures_verified"] == 2
    assert f["verified_records"] == 7 and f["closed_cleanly"] and f["unverified_tail_records"] == 0
    assert f["signature"] == "HMAC (verifier holds the secret), 2 verified"
    (f,) = files(verify(hmac_log()))
    assert f["signed"] is True and f["signatures_verified"] == 0
    assert f["signature"] == "HMAC (verifier holds the secret), NOT verified (no --key-file given)"


def test_hmac_signature_problems_name_their_checkpoint() -> None:
    v = verify(hmac_log(b"x" * 32), key=HMAC_KEY)
    (f,) = files(v)
    assert not v.ok and f["problems"] == []
    assert f["signature_problems"] == [
        "checkpoint 1: HMAC does not verify",
        "checkpoint 2: HMAC does not verify",
    ]
    assert f["verified_records"] == 0 and f["signatures_verified"] == 0
    unsigned = Log().poses(1).checkpoint().poses(1).checkpoint(final=True)
    (f,) = files(verify(unsigned, key=HMAC_KEY))
    assert f["signature_problems"][0] == "checkpoint 1 is unsigned but a key was given"
    trusted = VerifyKeys(trusted=(raw_public(Ed25519PrivateKey.generate()),))
    (f,) = files(verify(hmac_log(), key=trusted))
    assert f["signature_problems"][1] == "checkpoint 2 has an HMAC, not an Ed25519 signature"


def test_ed25519_checkpoints_verify_against_trusted_keys_and_name_their_signer() -> None:
    k1, k2 = Ed25519PrivateKey.generate(), Ed25519PrivateKey.generate()
    log = Log().poses(2).checkpoint(ed25519=k1).poses(2).checkpoint(ed25519=k2)
    log.poses(1).checkpoint(True, ed25519=k2)
    v = verify(log, key=VerifyKeys(trusted=(raw_public(k1), raw_public(k2))))
    (f,) = files(v)
    fp1, fp2 = fingerprint(k1), fingerprint(k2)
    assert v.ok and f["signed"] is True and f["signatures_verified"] == 3
    assert f["verified_records"] == 9 and f["closed_cleanly"]
    assert f["signed_spans"] == [
        {"fingerprint": fp1, "first_checkpoint": 1, "last_checkpoint": 1, "from_record": 0,
         "to_record": 4},
        {"fingerprint": fp2, "first_checkpoint": 2, "last_checkpoint": 3, "from_record": 4,
         "to_record": 9},
    ]  # fmt: skip
    assert f["signature"] == (
        f"signed by {fp1} (records 0-3), {fp2} (records 4-8), 3 signatures verified"
    )
    untrusted = verify(log)  # no key given: reported as not verified, not as a problem
    (f,) = files(untrusted)
    assert untrusted.ok and f["signature_problems"] == [] and f["verified_records"] == 9
    assert f["signature"] == (
        f"signed by {fp1} (records 0-3), {fp2} (records 4-8), NOT verified (no --trust key given)"
    )
    (f,) = files(verify(log, key=HMAC_KEY))
    assert f["signature_problems"][0] == "checkpoint 1 is Ed25519-signed, not HMAC"


def test_ed25519_signature_problems_name_the_checkpoint_and_the_key() -> None:
    k1, other = Ed25519PrivateKey.generate(), Ed25519PrivateKey.generate()
    log = Log().poses(2).checkpoint(ed25519=k1).poses(1).checkpoint(True, ed25519=k1)
    fp = fingerprint(k1)
    v = verify(log, key=VerifyKeys(trusted=(raw_public(other),)))
    (f,) = files(v)
    assert not v.ok and f["signature_problems"] == [
        f"checkpoint 1 is signed by {fp}, which is not a trusted key",
        f"checkpoint 2 is signed by {fp}, which is not a trusted key",
    ]
    assert f["signature"] == f"signed by {fp}, signature problems"
    forged = Log().poses(2).checkpoint(ed25519=k1)
    forged.decoded[forged.msgs[-1].data].dropped_total = 7  # a signed field changed
    (f,) = files(verify(forged, key=VerifyKeys(trusted=(raw_public(k1),))))
    assert f["signature_problems"] == [
        f"checkpoint 1: the Ed25519 signature by {fp} does not verify"
    ]
    (f,) = files(verify(Log().poses(1).checkpoint(True, ed25519=k1),
                        key=VerifyKeys(trusted=(raw_public(k1),))))  # fmt: skip
    assert f["signature"] == f"signed by {fp}, 1 signatures verified"


def test_an_unsigned_file_says_so() -> None:
    (f,) = files(verify(Log().poses(1).checkpoint(final=True)))
    assert f["signature"] == "chain only, unsigned" and f["signed"] is False


# Found by mutation testing of the rest of chain_check.py (signature_words, __post_init__,
# __getstate__, feed, _sig_fail, verdict, key_fingerprint; docs/mutation.md).


def test_at_most_20_signature_problems_are_listed_per_file() -> None:
    log = Log().poses(1)
    for _ in range(25):
        log.checkpoint(hmac_key=b"x" * 32).poses(1)
    (f,) = files(verify(log, key=HMAC_KEY))
    assert f["checkpoints"] == 25 and f["signatures_verified"] == 0
    assert f["signature_problems"] == [
        f"checkpoint {k}: HMAC does not verify" for k in range(1, 21)
    ]


def test_a_final_checkpoint_whose_signature_fails_does_not_close_the_file() -> None:
    """A checkpoint that fails its signature counts for nothing: neither the records before it
    nor the file's clean close (`_sig_fail` answers False)."""
    for log, key in ((hmac_log(b"x" * 32), HMAC_KEY), (Log().poses(2).checkpoint(True), HMAC_KEY)):
        (f,) = files(verify(log, key=key))
        assert f["signature_problems"] and f["closed_cleanly"] is False
    (f,) = files(verify(hmac_log(), key=HMAC_KEY))
    assert f["closed_cleanly"] is True


def test_a_verifier_sent_between_processes_keeps_its_verdict_and_goes_on() -> None:
    """The audit's second process pickles its verifier back to the first (tail_proc.py); if that
    fails, the first silently verifies the whole chain again itself. After Ed25519 checks (its
    cached public keys) and on topics met twice (its cached structs) the verifier pickles, the
    copy gives the same verdict, and it verifies the next file as the original does."""
    k = Ed25519PrivateKey.generate()
    a = Log("s", 0).poses(3).checkpoint(ed25519=k).poses(2).checkpoint(True, ed25519=k)
    b = Log("s", 1, prev=a.head).poses(2).checkpoint(True, ed25519=k)
    keys = VerifyKeys(trusted=(raw_public(k),))
    v = verify(a, key=keys)
    assert v.verdict()["files"][0]["signatures_verified"] == 2
    moved = pickle.loads(pickle.dumps(v))
    assert moved.verdict() == v.verdict()
    for w in (v, moved):
        w.start_file("f1.mcap")
        w.feed_chunk(b.msgs, b.decode)
    assert moved.ok and moved.verdict() == v.verdict() == verify(a, b, key=keys).verdict()
