"""`fleetsafe bench audit`: audit rate against plain iteration of the same file, same run.

Baselines: mcap's `make_reader(...).iter_messages()` (raw records) and
`iter_decoded_messages()` with `mcap_protobuf`'s decoder (what any consumer of the log pays to
look at the values). The audit reads, hash-checks, decodes, rebuilds the state, re-decides every
batch and runs every check. Rates are decisions per second of wall time; best of `--repeat`.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from replay.audit.run import audit_logs
from replay.scenario import ScenarioSpec, record_scenario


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


def _audit(path: Path) -> tuple[float, int]:
    t0 = time.perf_counter()
    rep = audit_logs([path]).report
    return time.perf_counter() - t0, int(rep["command_compliance"]["decisions"])


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--log", type=Path, help="audit this log (default: record one)")
    parser.add_argument("--drones", type=int, default=20)
    parser.add_argument("--seconds", type=float, default=20.0, help="log time to record")
    parser.add_argument("--repeat", type=int, default=3)


def run(args: argparse.Namespace) -> int:
    with tempfile.TemporaryDirectory() as tmp:
        path = args.log
        if path is None:
            spec = ScenarioSpec(n_drones=args.drones)
            path = record_scenario(Path(tmp), spec, args.seconds, 1_765_500_000_000_000_000)
        audit_logs([path])  # warm: the cap model precompute is shared by repeats
        best = {"raw": 1e9, "decoded": 1e9, "audit": 1e9}
        n = 0
        for _ in range(args.repeat):
            t, n = _plain(path, False)
            best["raw"] = min(best["raw"], t)
            t, _ = _plain(path, True)
            best["decoded"] = min(best["decoded"], t)
            t, n_audit = _audit(path)
            best["audit"] = min(best["audit"], t)
            assert n_audit == n
        size = path.stat().st_size
    rate = {k: n / v for k, v in best.items()}
    what = str(args.log) if args.log else f"{args.drones} drones, {args.seconds:g} s at 50 Hz"
    print(f"log: {n} decisions, {size / 1e6:.2f} MB ({what})")
    print(f"  mcap iter_messages (raw):          {rate['raw']:10.0f} decisions/s")
    print(f"  mcap iter_decoded_messages:        {rate['decoded']:10.0f} decisions/s")
    print(f"  fleetsafe audit (full):            {rate['audit']:10.0f} decisions/s")
    print(f"  audit / raw iteration:     {rate['audit'] / rate['raw']:.2f}")
    print(f"  audit / decoded iteration: {rate['audit'] / rate['decoded']:.2f}  (target >= 0.5)")
    return 0
