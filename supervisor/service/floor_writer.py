"""The writer process of `fleetsafe bench floor`'s minimal supervisor, and its reader.

Imports only the standard library; floor_probe.py runs it by path:

    python floor_writer.py write --log FILE [--chain record|frame] [--level 1]
    python floor_writer.py verify --log FILE

- write: reads handoff frames on stdin (`<II` length and record count, then a marshalled list
  of records, as floor_probe.py's `_Handoff` sends them) and appends them to FILE: an 8-byte
  magic naming the chain, then chunks (`<II` compressed length and record count, zlib of the
  links). A link is a record's length, the record and the SHA-256 of the previous link's hash
  and the record: one link per record (`--chain record`, each record marshalled again) or one
  per handoff frame (`--chain frame`). A chunk is written (unbuffered, no fsync) every 0.5 s and
  at the end, so a SIGKILL loses at most the last 0.5 s. Prints one JSON line at EOF.
- verify: reads FILE back, checks every link, and stops at a truncated tail; prints one JSON
  line (records, chain_ok, truncated).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import marshal
import os
import select
import struct
import sys
import time
import zlib
from typing import Any

FRAME = struct.Struct("<I")  # a record's length in a link
HANDOFF = struct.Struct("<II")  # a handoff frame's length and records (floor_probe.py writes it)
CHUNK = struct.Struct("<II")  # compressed length, records
MAGIC = {"record": b"FLOORv1r", "frame": b"FLOORv1f"}  # what each link of the chain covers
FLUSH_S = 0.5


def _cpu() -> float:
    t = os.times()
    return t.user + t.system


def write(args: argparse.Namespace) -> dict[str, Any]:
    """Frames of marshalled records on stdin -> a hash-chained, zlib-chunked file: a link per
    record (`--chain record`: the record marshalled again, its length and the SHA-256 of the
    previous link and the record), or a link per handoff frame (`--chain frame`)."""
    fd, buf = sys.stdin.fileno(), bytearray()
    prev, chunk, in_chunk, records, chunks = b"\0" * 32, bytearray(), 0, 0, 0
    sha, per_record = hashlib.sha256, args.chain == "record"
    next_flush = time.monotonic() + FLUSH_S
    with open(args.log, "wb", buffering=0) as out:
        out.write(MAGIC[args.chain])

        def flush() -> None:
            nonlocal chunk, in_chunk, chunks
            if in_chunk:
                z = zlib.compress(chunk, args.level)
                out.write(CHUNK.pack(len(z), in_chunk) + z)
                chunk, in_chunk, chunks = bytearray(), 0, chunks + 1

        while True:
            ready, _, _ = select.select([fd], [], [], max(0.0, next_flush - time.monotonic()))
            if ready:
                data = os.read(fd, 1 << 20)
                if not data:
                    break
                buf += data
                off = 0
                while len(buf) - off >= HANDOFF.size:
                    size, count = HANDOFF.unpack_from(buf, off)
                    start = off + HANDOFF.size
                    if len(buf) - start < size:
                        break
                    if per_record:
                        for r in marshal.loads(buf[start : start + size]):
                            body = marshal.dumps(r)
                            prev = sha(prev + body).digest()
                            chunk += FRAME.pack(len(body)) + body + prev
                    else:
                        body = bytes(buf[start : start + size])
                        prev = sha(prev + body).digest()
                        chunk += FRAME.pack(len(body)) + body + prev
                    in_chunk += count
                    records += count
                    off = start + size
                del buf[:off]
            if time.monotonic() >= next_flush:
                flush()
                next_flush = time.monotonic() + FLUSH_S
        flush()
    return {"records": records, "chunks": chunks, "cpu_total_s": round(_cpu(), 3)}


def verify(args: argparse.Namespace) -> dict[str, Any]:
    """Walk a writer's file: decompress each chunk, check the chain; a truncated tail ends it."""
    prev, records, truncated = b"\0" * 32, 0, False
    with open(args.log, "rb") as f:
        data = f.read()
    per_record = data[:8] == MAGIC["record"]
    if not per_record and data[:8] != MAGIC["frame"]:
        return {"records": 0, "chain_ok": False, "truncated": len(data) < 8}
    off = 8
    while off < len(data):
        if len(data) - off < CHUNK.size:
            truncated = True
            break
        size, _ = CHUNK.unpack_from(data, off)
        try:
            raw = zlib.decompress(data[off + CHUNK.size : off + CHUNK.size + size])
        except zlib.error:
            truncated = True
            break
        off += CHUNK.size + size
        pos = 0
        while pos < len(raw):
            (ln,) = FRAME.unpack_from(raw, pos)
            body, link = raw[pos + 4 : pos + 4 + ln], raw[pos + 4 + ln : pos + 36 + ln]
            if hashlib.sha256(prev + body).digest() != link:
                return {"records": records, "chain_ok": False, "truncated": truncated}
            records += 1 if per_record else len(marshal.loads(body))
            prev, pos = link, pos + 36 + ln
    return {"records": records, "chain_ok": True, "truncated": truncated}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("role", choices=("write", "verify"))
    p.add_argument("--log", required=True)
    p.add_argument("--chain", default="record", choices=tuple(MAGIC), help="write: a link per")
    p.add_argument("--level", type=int, default=1, help="write: zlib level")
    args = p.parse_args(argv)
    print(json.dumps({"write": write, "verify": verify}[args.role](args)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
