"""The hash-chain check of an audit, run in a second process next to the recomputation.

The chain is sequential within a file and shares nothing with the recomputation but the
bytes, so `ChainJob` reads the files again in a `spawn`ed child (a fresh interpreter: no
forked threads or locks) with the same truncation-tolerant reader and feeds every record to
`ChainVerifier`, decoding only the records the chain reads (Session, Checkpoint). The
parent keeps deciding meanwhile and collects the verifier at the end. Without a usable
child process the same function runs inline (`AuditOptions.chain_process=False`, the
default, feeds the verifier from the audit's own pass instead).
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path

from replay.audit.chain_check import ChainVerifier
from replay.decode import SchemaDecoder
from replay.reader import LogReader

_CHAIN_READS = ("fleetsafe.log.Session", "fleetsafe.log.Checkpoint")


def verify_files(paths: list[str], key: bytes | None) -> ChainVerifier:
    """Every record of every file, in name order, through one verifier (rotations chain)."""
    chain = ChainVerifier(key)
    decoder = SchemaDecoder()
    for path in paths:
        chain.start_file(Path(path).name)
        with open(path, "rb") as f:
            reader = LogReader(f)
            feed = chain.feed
            for msg in reader.messages():
                decoded = None
                if msg.schema in _CHAIN_READS:
                    decoded = decoder.decode(msg.schema, msg.data, reader.schema_data)
                feed(msg, decoded)
    return chain


class ChainJob:
    """`result()` is the verifier after every file; started at construction."""

    def __init__(self, paths: list[Path], key: bytes | None) -> None:
        self._args = ([str(p) for p in paths], key)
        self._pool: ProcessPoolExecutor | None = None
        self._future: Future[ChainVerifier] | None = None
        try:
            ctx = multiprocessing.get_context("spawn")
            self._pool = ProcessPoolExecutor(max_workers=1, mp_context=ctx)
            self._future = self._pool.submit(verify_files, *self._args)
        except (OSError, RuntimeError):  # no processes here (sandbox, interpreter shutdown)
            self._close()

    def _close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
        self._future = None

    def result(self) -> ChainVerifier:
        try:
            if self._future is not None:
                return self._future.result()
        except (OSError, RuntimeError, EOFError):  # the child died: check the chain here
            pass
        finally:
            self._close()
        return verify_files(*self._args)
