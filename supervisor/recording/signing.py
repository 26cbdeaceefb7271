"""Ed25519 signatures over the hash chain's checkpoints, and the key files they use.

A checkpoint states (record_count, h_count) for the records before it; h_count commits to every
one of them and, through the chain's genesis, to the session id and file sequence. Signing

    "fleetsafe-checkpoint-ed25519-v1" | u64 record_count | u8 final | u64 dropped_total
        | u32 file_seq | h_count (32 bytes)

(little-endian) with the recorder's Ed25519 private key lets anyone holding only the public key
verify every record up to that checkpoint, and gives them no way to forge one (an HMAC's
verifier holds the signing secret). Key fingerprint: the first 32 hex digits of the SHA-256 of
the raw 32-byte public key. `fleetsafe keys new PATH` writes PATH (PKCS#8 PEM, mode 600) and
PATH.pub (SubjectPublicKeyInfo PEM). docs/recording.md ("Verifying a log without fleetsafe").
"""

from __future__ import annotations

import argparse
import hashlib
import os
import stat
import struct
import sys
from pathlib import Path

from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

TAG = b"fleetsafe-checkpoint-ed25519-v1"
SCHEME = "ed25519"
_HEAD = struct.Struct("<QBQI")
PEM_PRIVATE = b"-----BEGIN PRIVATE KEY-----"


def fingerprint(public_raw: bytes) -> str:
    return hashlib.sha256(public_raw).hexdigest()[:32]


def signed_message(
    record_count: int, final: bool, dropped_total: int, file_seq: int, chain_sha256: bytes
) -> bytes:
    return TAG + _HEAD.pack(record_count, int(final), dropped_total, file_seq) + chain_sha256


class Signer:
    """An Ed25519 private key, its raw public key and fingerprint."""

    def __init__(self, key: Ed25519PrivateKey) -> None:
        self.key = key
        self.public_raw = key.public_key().public_bytes(
            serialization.Encoding.Raw, serialization.PublicFormat.Raw
        )
        self.fingerprint = fingerprint(self.public_raw)

    def sign(self, message: bytes) -> bytes:
        return self.key.sign(message)


def load_private_key(path: Path, allow_open_permissions: bool = False) -> Ed25519PrivateKey:
    """A PKCS#8 PEM Ed25519 private key file (mode 600 unless allowed). Raises ValueError."""
    try:
        mode = path.stat().st_mode
        data = path.read_bytes()
    except OSError as exc:
        raise ValueError(f"{path}: {exc.strerror or exc}") from exc
    if not allow_open_permissions and mode & (stat.S_IRWXG | stat.S_IRWXO):
        raise ValueError(f"{path}: readable by group or others (mode {stat.S_IMODE(mode):o})")
    try:
        key = serialization.load_pem_private_key(data, password=None)
    except (ValueError, TypeError) as exc:
        raise ValueError(f"{path}: not an unencrypted PEM private key: {exc}") from exc
    if not isinstance(key, Ed25519PrivateKey):
        raise ValueError(f"{path}: a {type(key).__name__}, not an Ed25519 private key")
    return key


def new_key_pair(path: Path) -> Signer:
    """Write a new key pair: `path` (private, mode 600, never overwritten) and `path`.pub."""
    key = Ed25519PrivateKey.generate()
    pem = key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )
    pub = key.public_key().public_bytes(
        serialization.Encoding.PEM, serialization.PublicFormat.SubjectPublicKeyInfo
    )
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(pem)
    Path(f"{path}.pub").write_bytes(pub)
    return Signer(key)


# ---------------------------------------------------------------------- `fleetsafe keys`


def add_arguments(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="keys_command", metavar="ACTION", required=True)
    new = sub.add_parser("new", help="write a new Ed25519 key pair: PATH (mode 600), PATH.pub")
    new.add_argument("path", type=Path, metavar="PATH", help="the private key file to create")


def run(args: argparse.Namespace) -> int:
    try:
        signer = new_key_pair(args.path)
    except FileExistsError:
        print(f"fleetsafe keys: {args.path}: exists; not overwritten", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"fleetsafe keys: {args.path}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    print(f"private key: {args.path} (mode 600; set [recording] signing_key_file to it)")
    print(f"public key:  {args.path}.pub (give it to the assessor: fleetsafe audit --trust)")
    print(f"fingerprint: {signer.fingerprint}")
    return 0
