"""The recorder's writer loop on a recorded stream: CPU per served command, both sides of the pipe.

`python -m supervisor.recording.bench_writer --drones 500 --batch 100`

What `fleetsafe bench loop --record` runs, without the supervisor around it: the sink calls of
`bench loop`'s rig (N JSON drones, K commands an iteration, a pose every fifth command, a
detector frame at 10 Hz) are captured once, then packed and marshalled as the recorder's
sender does (the decision process's side), and unmarshalled and written by the writer's own
loop (`writer_loop._Loop._write`, a `LogWriter` flushed every 8 messages) into a fixed
directory. It prints the CPU µs per served command of each side, best of `--repeat`, and the
SHA-256 of the files written: the same stream gives the same digest, so two versions of the
code that print the same digest wrote the same bytes (records, chain, checkpoints, chunks).
`--stages` adds the writer's CPU by stage (`stages`). `--configs` adds the digests of the
same stream written rotated, lz4 with message indexes, uncompressed, and signed with an HMAC
and an Ed25519 key (fixed keys), for the same comparison.
The figures in `encoding.pose_record`, `decision_columns.encode_batch` and `transfer` were
measured with it (issue 20).
"""

from __future__ import annotations

import argparse
import hashlib
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

from supervisor.core.decision import DecisionBatch
from supervisor.recording import transfer, writer_loop
from supervisor.recording.service_hook import artifacts, recorder_config
from supervisor.recording.session import SessionInfo
from supervisor.recording.writer import LogWriter
from supervisor.service import bench_loop, setup

ITEMS_PER_MESSAGE = 300  # about what the sender packs every 10 ms at 25,000 commands/s
FLUSH_EVERY = 8  # messages


class _Capture:
    def __init__(self) -> None:
        self.calls: list[tuple[Any, ...]] = []

    def on_input(self, kind: str, key: str, recv_ns: int, value: Any) -> None:
        self.calls.append((kind, key, recv_ns, value))

    def on_decisions(self, batch: DecisionBatch, rows: Any, reasons: Any = None) -> None:
        if len(rows):
            self.calls.append((batch, tuple(rows), reasons))

    def close(self) -> None:
        return None

    def health(self) -> dict[str, object]:
        return {"kind": "capture"}


def capture(n: int, k: int, commands: int) -> tuple[int, list[tuple[Any, ...]]]:
    """(served commands, the sink calls) of `commands` commands, K an iteration, after a
    warm-up that poses every drone."""
    sink = _Capture()
    rig = bench_loop._Rig(n, sink, bench_loop.fleet_config(n, None))
    rig.cpu_per_command_us(n, 5 * n)
    sink.calls.clear()
    served = rig.served
    rig.cpu_per_command_us(k, commands)
    return rig.served - served, sink.calls


def pack(calls: list[tuple[Any, ...]], ids: tuple[str, ...]) -> list[Any]:
    index = {d: i for i, d in enumerate(ids)}
    out, seq = [], 0
    for c in calls:
        if isinstance(c[0], DecisionBatch):
            seq += 1
            out.append(transfer.pack_decisions(c[0], c[1], seq, index, ids, c[2]))
        else:
            out.append(transfer.pack_input(*c))
    return out


def messages(packed: list[Any], now_ns: int) -> list[bytes]:
    return [
        transfer.dumps(("I", now_ns, 0, packed[i : i + ITEMS_PER_MESSAGE]))
        for i in range(0, len(packed), ITEMS_PER_MESSAGE)
    ]


# --configs: recorder configs whose files a change could write differently from the default's
# (rotation, so Snapshot records and chains across files; lz4 and message indexes; no
# compression; checkpoints signed with an HMAC key and with an Ed25519 key), each with its
# signing key (fixed, so the digests compare between runs)
CONFIGS: dict[str, tuple[dict[str, Any], Any]] = {
    "rotated, lz4, message index, HMAC": (
        {"compression": "lz4", "message_index": True, "rotate_max_bytes": 64 * 1024,
         "chunk_size_bytes": 4096}, b"k" * 32),
    "rotated, uncompressed, Ed25519": (
        {"compression": "none", "rotate_max_bytes": 100_000},
        Ed25519PrivateKey.from_private_bytes(bytes(range(32)))),
}  # fmt: skip


def write(
    blobs: list[bytes],
    directory: Path,
    fleet: Any,
    session: SessionInfo,
    updates: dict[str, Any],
    key: Any = None,
) -> tuple[str, int]:
    """Write the stream with the writer's loop (a flush and a rotation check every
    FLUSH_EVERY messages, as its periodic flush does); (the SHA-256 of the files written,
    how many). `updates`: recorder config fields (the record formats among them); `key`: the
    signing key, if any."""
    t0 = bench_loop.T0_NS
    shutil.rmtree(directory, ignore_errors=True)
    config = recorder_config(fleet).model_copy(update={"directory": directory, **updates})
    w = LogWriter(config, session, "bench-writer", t0, key)
    w.open_next(t0)
    loop = writer_loop._Loop(None, w, config, t0, lambda: 0.0)  # type: ignore[arg-type]
    for j, blob in enumerate(blobs):
        loop._write(transfer.loads(blob)[3])
        if j % FLUSH_EVERY == FLUSH_EVERY - 1:
            w.flush(t0 + j * 1000, 0)
            w.maybe_rotate(t0 + j * 1000, 0)
    w.close(t0 + 10**9, 0)
    if loop.error is not None:
        raise RuntimeError(loop.error)
    return hashlib.sha256(b"".join(f.read_bytes() for f in w.files)).hexdigest(), len(w.files)


class _Collect:
    """A stand-in for `LogWriter` that keeps the records the loop makes."""

    def __init__(self) -> None:
        self.records: list[Any] = []
        self.write = self.records.append


def stages(
    blobs: list[bytes],
    directory: Path,
    fleet: Any,
    session: SessionInfo,
    updates: dict[str, Any],
    repeat: int,
) -> dict[str, float]:
    """The writer's CPU by stage, best of `repeat` each (s): the records of the inputs
    (commands and poses, made by the writer's loop from each message's input items; with
    inputs per batch, a run ends at an input of the other kind or at the message's end), the
    records of the decision batches, and `LogWriter.write` of all the records made beforehand
    (chain, MCAP, snapshot; flushed as `write` flushes). What is left of the whole is
    unmarshalling and the loop itself."""
    config = recorder_config(fleet).model_copy(update={"directory": directory, **updates})
    messages = [transfer.loads(blob)[3] for blob in blobs]
    inputs = [[it for it in items if it[0] in ("C", "P")] for items in messages]
    batches = [[it for it in items if it[0] == "B"] for items in messages]

    def records_of(parts: list[list[Any]]) -> list[list[Any]]:
        out = []
        collect = _Collect()  # one loop for the stream, as the writer has
        loop = writer_loop._Loop(None, collect, config, 0, lambda: 0.0)  # type: ignore[arg-type]
        for items in parts:
            loop._write(items)
            out.append(collect.records[:])
            collect.records.clear()
        return out

    records = records_of(messages)

    def write_all() -> None:
        t0 = bench_loop.T0_NS
        shutil.rmtree(directory, ignore_errors=True)
        w = LogWriter(config, session, "bench-writer", t0, None)
        w.open_next(t0)
        for j, message in enumerate(records):
            for r in message:
                w.write(r)
            if j % FLUSH_EVERY == FLUSH_EVERY - 1:
                w.flush(t0 + j * 1000, 0)
        w.close(t0 + 10**9, 0)

    return {
        "inputs' records": best_cpu_s(lambda: records_of(inputs), repeat),
        "batches' records": best_cpu_s(lambda: records_of(batches), repeat),
        "LogWriter.write": best_cpu_s(write_all, repeat),
    }


def best_cpu_s(fn: Any, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        c0 = time.process_time()
        fn()
        best = min(best, time.process_time() - c0)
    return best


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--drones", type=int, default=500)
    p.add_argument("--batch", type=int, default=100, help="commands an iteration")
    p.add_argument("--commands", type=int, default=20_000)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--decision-records", choices=("per_batch", "per_drone"), default="per_batch")
    p.add_argument("--input-records", choices=("per_batch", "per_input"), default="per_batch")
    p.add_argument(
        "--configs", action="store_true",
        help="also write the stream rotated, lz4 with message indexes, uncompressed, HMAC- and "
        "Ed25519-signed, and print each one's digest (not timed)",
    )  # fmt: skip
    p.add_argument(
        "--stages", action="store_true",
        help="also the writer's CPU by stage: inputs' records, batches' records, LogWriter.write",
    )  # fmt: skip
    p.add_argument(
        "--directory", type=Path, default=Path(tempfile.gettempdir()),
        help="the log is written to DIRECTORY/fleetsafe-bench-writer and removed again; its "
        "path is in the Session record, so digests compare between runs with the same one",
    )  # fmt: skip
    args = p.parse_args(argv)
    served, calls = capture(args.drones, args.batch, args.commands)
    directory = args.directory / "fleetsafe-bench-writer"
    fleet = bench_loop.fleet_config(args.drones, directory)
    loaded = setup.load_model(fleet)
    session = SessionInfo.from_core(
        fleet.supervisor_id, loaded.model, setup.new_fleet(fleet, loaded),
        setup.new_detections(fleet), loaded.timeouts, artifacts(fleet),
        fleet.model_dump(mode="json"),
    )  # fmt: skip
    ids = session.drone_ids
    packed = pack(calls, ids)
    blobs = messages(packed, bench_loop.T0_NS)
    pack_s = best_cpu_s(lambda: messages(pack(calls, ids), bench_loop.T0_NS), args.repeat)
    digest = ""

    formats = {
        "decision_records": args.decision_records,
        "input_records": args.input_records,
    }

    def run() -> None:
        nonlocal digest
        digest = write(blobs, directory, fleet, session, formats)[0]

    write_s = best_cpu_s(run, args.repeat)
    others = [
        (name, *write(blobs, directory, fleet, session, {**formats, **updates}, key))
        for name, (updates, key) in (CONFIGS.items() if args.configs else ())
    ]
    by_stage = stages(blobs, directory, fleet, session, formats, args.repeat) if args.stages else {}
    shutil.rmtree(directory, ignore_errors=True)
    us = 1e6 / max(served, 1)
    print(
        f"bench writer: {args.drones} drones, {args.batch} commands an iteration, {served} "
        f"served, {len(calls)} sink calls, decisions {args.decision_records}, inputs "
        f"{args.input_records}; CPU per served command, "
        f"best of {args.repeat}"
    )
    print(f"  decision process (pack + marshal): {pack_s * us:6.2f} µs")
    print(f"  writer (unmarshal + encode + chain + MCAP): {write_s * us:6.2f} µs")
    for name, stage_s in by_stage.items():
        print(f"    of which {name}: {stage_s * us:6.2f} µs")
    print(f"  files sha256 {digest}")
    for name, other, files in others:
        print(f"  {name} ({files} files): sha256 {other}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
