"""The fuzzing client, in its own process (so its publishing never holds the test's GIL).

    python tests/faults/fuzz_publisher.py --connect EP --per-key 10000 --rounds 5 --seed 1

Prints `ready`; then for each line `fuzz` (or `valid`) on stdin publishes the next fuzzed (or
valid: the control) round's payloads on the same keys at the same pace (about 2,500 payloads/s
over all keys) and prints `done <payloads>`; exits at end of input. Each valid payload is
padded to the length of the fuzzed one it mirrors, so both kinds of round move the same bytes.
Every payload is generated before `ready`, so nothing is built while the others are measured.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import time
from pathlib import Path

import zenoh

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from tests.faults.fuzz_payloads import FUZZ_KEYS, fuzz, valid_payload


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--connect", required=True)
    parser.add_argument("--per-key", type=int, default=10_000)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--seed", type=int, default=20261212)
    args = parser.parse_args()
    rng = random.Random(args.seed)
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([args.connect]))
    per_round = args.per_key // args.rounds
    base_ns = time.time_ns()  # valid stamps: increasing per key, in the past when sent
    fuzzed = [
        [[fuzz(k, rng) for k in FUZZ_KEYS] for _ in range(per_round)] for _ in range(args.rounds)
    ]
    # the control: valid payloads on the same keys, each as long as the fuzzed one it mirrors
    valid = [
        [
            [
                valid_payload(k, base_ns + (r * per_round + i) * 1000, len(p))
                for k, p in zip(FUZZ_KEYS, payloads, strict=True)
            ]
            for i, payloads in enumerate(batch)
        ]
        for r, batch in enumerate(fuzzed)
    ]
    rounds = {"fuzz": fuzzed, "valid": valid}
    with zenoh.open(conf) as session:
        pubs = [session.declare_publisher(k) for k in FUZZ_KEYS]
        print("ready", flush=True)
        for line in sys.stdin:
            kind = line.strip()
            if kind not in rounds or not rounds[kind]:
                break
            for i, payloads in enumerate(rounds[kind].pop(0)):
                for pub, payload in zip(pubs, payloads, strict=True):
                    pub.put(payload)
                if i % 5 == 4:
                    time.sleep(0.01)
            print(f"done {per_round * len(pubs)}", flush=True)
        for pub in pubs:
            pub.undeclare()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
