"""`fleetsafe bench audit`: audit rate against plain iteration of the same file, same run.

Baselines: mcap's `make_reader(...).iter_messages()` (raw records) and
`iter_decoded_messages()` with `mcap_protobuf`'s decoder (what any consumer of the log pays to
look at the values). The audit reads, hash-checks, decodes, rebuilds the state, re-decides every
batch and runs every check. Rates are decisions per second of wall time; best of `--repeat`
interleaved rounds (this VM's noise moves single rounds by tens of percent), and the range of
the per-round ratios. The target, half the raw iteration's rate or more, is against the raw one.
The audit runs twice: with a second (forked) process that verifies the hash chain and
re-decides the log's tail (`AuditOptions(chain_process=True)`), and in one process. Its CPU
time (this process plus the reaped child) is set against the baselines' CPU time, so the
parallel win cannot hide extra work.

The log is signed (Ed25519 checkpoints, a fresh key made for the run, audited with `--trust`)
unless `--unsigned`; the cost of signing and of verifying one checkpoint is measured in the
same run and printed per checkpoint and per log.
"""

from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from replay.audit.run import AuditOptions, audit_logs
from replay.scenario import ScenarioSpec, record_scenario
from supervisor.arguments import mcap_file, number_in


def _cpu() -> float:
    """CPU seconds of this process and of its children that have been waited for."""
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + c.ru_utime + c.ru_stime


def _plain(path: Path, decoded: bool) -> tuple[float, int]:
    t0 = time.perf_counter()
    n = 0
    with open(path, "rb") as f:
        if decoded:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            for _s, ch, _m, _d in reader.iter_decoded_messages(log_time_order=False):
                n += ch.topic.endswith("/decision")
        else:
            for _s, ch, _m in make_reader(f).iter_messages(log_time_order=False):
                n += ch.topic.endswith("/decision")
    return time.perf_counter() - t0, n


_TRUSTED: tuple[bytes, ...] = ()  # the run's public key when the log is signed


def _audit(path: Path, chain_process: bool) -> tuple[float, int]:
    t0 = time.perf_counter()
    opts = AuditOptions(chain_process=chain_process, trusted=_TRUSTED)
    rep = audit_logs([path], opts).report
    return time.perf_counter() - t0, int(rep["command_compliance"]["decisions"])


def _signing_cost_us(key_path: Path, n: int = 2000) -> tuple[float, float]:
    """(sign, verify) microseconds per checkpoint, best of 3 rounds of `n`."""
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PublicKey

    from supervisor.recording.signing import Signer, load_private_key, signed_message

    signer = Signer(load_private_key(key_path))
    pub = Ed25519PublicKey.from_public_bytes(signer.public_raw)
    msgs = [signed_message(1000 + i, False, 0, 0, bytes(32)) for i in range(n)]
    best_sign = best_verify = 1e9
    for _ in range(3):
        t0 = time.perf_counter()
        sigs = [signer.sign(m) for m in msgs]
        t1 = time.perf_counter()
        for m, sig in zip(msgs, sigs, strict=True):
            pub.verify(sig, m)
        t2 = time.perf_counter()
        best_sign, best_verify = min(best_sign, t1 - t0), min(best_verify, t2 - t1)
    return best_sign / n * 1e6, best_verify / n * 1e6


# Runs `fleetsafe audit` in a fresh interpreter and prints the peak RSS of it and its forked
# child (a wait()ed-for descendant's ru_maxrss is the largest of theirs; KiB on Linux).
_PEAK = (
    "import resource, subprocess, sys\n"
    "subprocess.run([sys.executable, '-m', 'supervisor.cli', 'audit', *sys.argv[1:]],"
    " stdout=subprocess.DEVNULL, check=False)\n"
    "print(resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss)\n"
)


def _peak_rss_mb(path: Path, processes: int, trust: list[str]) -> float:
    out = subprocess.run(
        [sys.executable, "-c", _PEAK, str(path), "--processes", str(processes), "--quiet", *trust],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return int(out.split()[-1]) / 1024


def _timed(fn: object, *args: object) -> tuple[float, float, int]:
    """(wall s, CPU s, decisions) of one call."""
    c0 = _cpu()
    wall, n = fn(*args)  # type: ignore[operator]
    return wall, _cpu() - c0, n


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--log", type=mcap_file, help="audit this log (default: record one)")
    parser.add_argument(
        "--drones", type=number_in(1, 10_000, integer=True), default=20, help="recorded fleet"
    )
    parser.add_argument(
        "--seconds",
        type=number_in(0.0, 3600.0, low_open=True),
        default=20.0,
        help="log time to record",
    )
    parser.add_argument(
        "--repeat", type=number_in(1, 100, integer=True), default=5, help="runs; best is kept"
    )
    parser.add_argument(
        "--unsigned", action="store_true", help="record the log without Ed25519 signatures"
    )


def run(args: argparse.Namespace) -> int:
    global _TRUSTED
    with tempfile.TemporaryDirectory() as tmp:
        path = args.log
        key_path: Path | None = None
        trust: list[str] = []
        if not args.unsigned:
            from supervisor.recording.signing import new_key_pair

            key_path = Path(tmp) / "bench.key"
            _TRUSTED = (new_key_pair(key_path).public_raw,)
            trust = ["--trust", f"{key_path}.pub"]
        if path is None:
            spec = ScenarioSpec(n_drones=args.drones)
            path = record_scenario(
                Path(tmp) / "log", spec, args.seconds, 1_765_500_000_000_000_000,
                signing_key_file=key_path,
            )  # fmt: skip
        elif args.log is not None:
            _TRUSTED, trust = (), []  # a given log: verified as it is, no key of ours
        warm = audit_logs([path], AuditOptions(trusted=_TRUSTED))  # the cap model is shared
        chain = warm.report["hash_chain"]["files"]
        checkpoints = sum(f["checkpoints"] for f in chain)
        signature = "; ".join(sorted({f["signature"] for f in chain}))
        runs = {
            "raw": (_plain, False),
            "decoded": (_plain, True),
            "audit": (_audit, True),
            "audit1": (_audit, False),
        }
        best = {k: 1e9 for k in runs}
        cpu = {k: 1e9 for k in runs}
        rounds: dict[str, list[float]] = {"audit": [], "audit1": []}  # raw wall / audit wall
        n = 0
        for _ in range(args.repeat):
            walls = {}
            for k, (fn, arg) in runs.items():
                wall, used, got = _timed(fn, path, arg)
                walls[k] = wall
                best[k] = min(best[k], wall)
                cpu[k] = min(cpu[k], used)
                if k == "raw":
                    n = got
                assert got == n
            for k, r in rounds.items():
                r.append(walls["raw"] / walls[k])
        size = path.stat().st_size
        peak = {k: _peak_rss_mb(path, k, trust) for k in (2, 1)}
        cost = _signing_cost_us(key_path) if key_path is not None else None
    rate = {k: n / v for k, v in best.items()}
    crate = {k: n / v for k, v in cpu.items()}
    what = str(args.log) if args.log else f"{args.drones} drones, {args.seconds:g} s at 50 Hz"
    print(f"log: {n} decisions, {size / 1e6:.2f} MB ({what}), {checkpoints} checkpoints")
    print(f"  checkpoints: {signature}")
    if cost is not None:
        sign_us, verify_us = cost
        print(
            f"  Ed25519 per checkpoint: sign {sign_us:.0f} us, verify {verify_us:.0f} us "
            f"({checkpoints * sign_us / 1e3:.1f} ms and {checkpoints * verify_us / 1e3:.1f} ms "
            "for this log's checkpoints)"
        )
    print(f"  mcap iter_messages (raw):          {rate['raw']:10.0f} decisions/s")
    print(f"  mcap iter_decoded_messages:        {rate['decoded']:10.0f} decisions/s")
    two, one = "chain + tail in a 2nd process", "one process"
    print(f"  fleetsafe audit (full, {two}): {rate['audit']:10.0f} decisions/s")
    print(f"  fleetsafe audit (full, {one}):{' ' * 19} {rate['audit1']:10.0f} decisions/s")
    for k, what in (("audit", "2 processes"), ("audit1", "1 process")):
        lo, hi = min(rounds[k]), max(rounds[k])
        print(
            f"  audit ({what}) / raw iteration:     wall {rate[k] / rate['raw']:.2f}"
            f"  CPU {crate[k] / crate['raw']:.2f}  (target >= 0.5; rounds {lo:.2f}-{hi:.2f})"
        )
        print(
            f"  audit ({what}) / decoded iteration: wall {rate[k] / rate['decoded']:.2f}"
            f"  CPU {crate[k] / crate['decoded']:.2f}"
        )
    print(
        f"  peak RSS of a fresh `fleetsafe audit` (largest of its processes): "
        f"{peak[2]:.0f} MB with 2 processes, {peak[1]:.0f} MB with 1, for a {size / 1e6:.1f} MB log"
    )
    return 0
