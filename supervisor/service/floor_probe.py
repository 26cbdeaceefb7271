"""The processes of `fleetsafe bench floor`: the least a Python safety supervisor on zenoh does.

This file imports nothing but the standard library and zenoh, and `bench_floor` runs it by its
path (`python floor_probe.py ROLE ...`), so the measuring processes load nothing of fleetsafe.
It asks what any supervisor built on zenoh-python must pay per served command, against a bare
relay on the same transport, measured the same way (docs/service.md, "The floor").

- send: DRONES x RATE Hz commands `{"stamp_ns","velocity_mps"}` on `bench/d<i>/cmd_vel` and
  POSE_RATE Hz poses `{"stamp_ns","position_m","orientation_wxyz","velocity_mps"}` on
  `bench/d<i>/pose`, spread evenly over 2 ms ticks, `Session.put` with string keys, as a client.
- recv: subscribes `bench/*/cmd_vel_limited` as a client; stamps arrivals, parses after.
- relay: subscribes `bench/*/cmd_vel` only (as fleetsafe's bench_relay.py: no poses) and
  republishes each payload unchanged on `bench/d<i>/cmd_vel_limited`.
- minimal: subscribes commands and poses; parses and validates each (types, lengths, finite
  numbers); keeps each drone's newest pose and command; per served command a scalar speed cap
  (stopping distance to one fixed person) and staleness checks (hover when the pose or the
  command is older than 0.2 s, or invalid, or the pose is missing), clamps, encodes a limited
  command with its cap and binding and puts it. It hands every input and every decision to a
  writer process (floor_writer.py beside this file, fed marshalled batches through a pipe),
  which appends length-prefixed records with a SHA-256 chain per record to a file, zlib per
  chunk, a chunk written every 0.5 s.
  `--parse native` decodes with msgspec's typed schemas instead (the probe's one import beyond
  the standard library and zenoh, made only then).
- steps: times each of minimal's steps in process, without zenoh.

Middle roles listen (peer); send and recv connect as clients; multicast scouting is off. Each
prints `ready`, then reads one line "T0 WARM WINDOW" (wall ns, s, s): the sender sends from T0
for WARM + WINDOW s; the middle reports its CPU (os.times, all threads) and what it handled over
[T0 + WARM, T0 + WARM + WINDOW), the writer's CPU from /proc over the same window, and exits
DRAIN_S later with one JSON line.
--put: `pub` declared publishers and the inputs' key expressions declared (what fleetsafe and
its bench relay do), or `str` (`Session.put` with string keys). --input: `ring` (RingChannels
drained by the loop thread) or `callback` (zenoh's receive thread appends to a deque).
"""

from __future__ import annotations

import argparse
import collections
import fcntl
import functools
import hashlib
import json
import marshal
import math
import os
import struct
import subprocess
import sys
import threading
import time
import timeit
import zlib
from collections.abc import Callable
from typing import Any

import zenoh

CMD, POSE, OUT = "bench/d{i}/cmd_vel", "bench/d{i}/pose", "bench/d{i}/cmd_vel_limited"
TICK_S, POLL_IDLE_S, DRAIN_S = 0.002, 0.0005, 1.0
POSE_TIMEOUT_NS = CMD_TIMEOUT_NS = 200_000_000
PERSON_M = (0.0, 0.0, 0.0)  # one fixed person
MIN_SEPARATION_M, BRAKE_MPS2, REACTION_S, MAX_SPEED_MPS = 0.5, 2.0, 0.1, 3.0
HOVERS = ("pose_missing", "pose_stale", "command_stale", "command_invalid")
LIMITED = (
    b'{"stamp_ns":%d,"cmd_stamp_ns":%d,"velocity_mps":[%.6g,%.6g,%.6g],"cap_mps":%.6g,'
    b'"binding":"%s"}'
)
FRAME = struct.Struct("<I")  # a record's length, in the writer's chunks
HANDOFF = struct.Struct("<II")  # a handoff frame's length and records: floor_writer.py reads it
Parser = Callable[[bytes], "tuple[int, Any] | None"]  # (stamp_ns, position or velocity)
WRITER = os.path.join(os.path.dirname(os.path.abspath(__file__)), "floor_writer.py")
# the C scanner, without json.loads' per-call set-up
_SCAN = json.JSONDecoder().scan_once  # type: ignore[attr-defined]


def _parse(payload: bytes) -> Any:
    """One JSON document, as json.loads gives it; the C scanner straight when it can."""
    text = payload.decode()
    try:
        value, end = _SCAN(text, 0)
    except StopIteration:  # not a value at offset 0 (leading space, say): json.loads decides
        end = -1
    return value if end == len(text) else json.loads(text)


def _session(args: argparse.Namespace, listen: bool) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"' if listen else '"client"')
    conf.insert_json5(
        ("listen" if listen else "connect") + "/endpoints", json.dumps([args.endpoint])
    )
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def _start() -> tuple[int, int, int]:
    """`ready`, then the start line: (T0, window start, window end) in wall ns."""
    print("ready", flush=True)
    t0, warm_s, window_s = sys.stdin.readline().split()
    a = int(t0) + int(float(warm_s) * 1e9)
    return int(t0), a, a + int(float(window_s) * 1e9)


def _sleep_until(t_ns: int) -> None:
    while (left := t_ns - time.time_ns()) > 0:
        time.sleep(left / 1e9)


def _proc_cpu_s(pid: int, path: str = "") -> float:
    with open(path or f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _window(a_ns: int, b_ns: int, snap: Any) -> list[Any]:
    """A thread that takes `snap()` at the window's start and end, into the returned list."""
    marks: list[Any] = []

    def run() -> None:
        for t in (a_ns, b_ns):
            _sleep_until(t)
            marks.append(snap())

    threading.Thread(target=run, daemon=True).start()
    return marks


def _cpu() -> float:
    t = os.times()
    return t.user + t.system


def _main_thread_cpu_s() -> float:
    """CPU seconds of this process's main thread (the loop that takes, decides and puts); the
    rest of the process is zenoh's native threads (and the idle window thread)."""
    return _proc_cpu_s(os.getpid(), f"/proc/self/task/{os.getpid()}/stat")


def _outputs(s: zenoh.Session, args: argparse.Namespace) -> tuple[list[Any], list[Any]]:
    """Per drone, a put(payload); and what must be held (declared key expressions)."""
    n = args.drones
    if args.put == "str":
        return [functools.partial(s.put, OUT.format(i=i)) for i in range(n)], []
    held = [s.declare_keyexpr(k.format(i=i)) for i in range(n) for k in (POSE, CMD)]
    pubs = [s.declare_publisher(OUT.format(i=i)) for i in range(n)]
    return [p.put for p in pubs], held + pubs


class _Input:
    """One wildcard subscription: a RingChannel drained with `take`, or a direct callback
    (on zenoh's receive thread) appending (key, payload) to a deque that `take` empties."""

    def __init__(self, s: zenoh.Session, key: str, args: argparse.Namespace) -> None:
        self.queue: collections.deque[tuple[str, bytes]] = collections.deque()
        self.sub: Any
        if args.input == "ring":
            self.sub = s.declare_subscriber(
                key, zenoh.handlers.RingChannel(max(16384, 4 * args.drones))
            )
        else:
            push = self.queue.append
            cb: Any = zenoh.handlers.Callback(
                lambda x: push((str(x.key_expr), x.payload.to_bytes())), indirect=False
            )
            self.sub = s.declare_subscriber(key, cb)
        self.ring = args.input == "ring"

    def take(self) -> list[tuple[str, bytes]]:
        out = []
        if self.ring:
            while (x := self.sub.try_recv()) is not None:
                out.append((str(x.key_expr), x.payload.to_bytes()))
        else:
            pop, q = self.queue.popleft, self.queue
            for _ in range(len(q)):
                out.append(pop())
        return out


def relay(args: argparse.Namespace) -> dict[str, Any]:
    with _session(args, listen=True) as s:
        puts, held = _outputs(s, args)
        index = {CMD.format(i=i): i for i in range(args.drones)}
        cmds = _Input(s, "bench/*/cmd_vel", args)
        _, a_ns, b_ns = _start()
        done = [0]
        marks = _window(a_ns, b_ns, lambda: (_cpu(), done[0], _main_thread_cpu_s()))
        stop_ns = b_ns + int(DRAIN_S * 1e9)
        while time.time_ns() < stop_ns:
            got = cmds.take()
            for key, payload in got:
                i = index.get(key)
                if i is not None:
                    puts[i](payload)
                    done[0] += 1
            if not got:
                time.sleep(POLL_IDLE_S)
        del held
    (c0, n0, m0), (c1, n1, m1) = marks
    return {"handled": n1 - n0, "cpu_s": round(c1 - c0, 3), "main_thread_cpu_s": round(m1 - m0, 3)}


def _vec(v: Any, n: int) -> bool:
    """A list of n finite numbers (a sum overflowing to inf is refused too: conservative)."""
    if type(v) is not list or len(v) != n:
        return False
    for c in v:
        if type(c) is not float and type(c) is not int:  # bool is neither
            return False
    return math.isfinite(sum(v))


def _cap_mps(p: list[float]) -> tuple[float, bytes]:
    """Speed whose stopping distance (reaction + braking) stays outside the person's margin."""
    dx, dy, dz = p[0] - PERSON_M[0], p[1] - PERSON_M[1], p[2] - PERSON_M[2]
    room_m = math.sqrt(dx * dx + dy * dy + dz * dz) - MIN_SEPARATION_M
    if room_m <= 0.0:
        return 0.0, b"separation"
    ar = BRAKE_MPS2 * REACTION_S
    cap = -ar + math.sqrt(ar * ar + 2.0 * BRAKE_MPS2 * room_m)
    return (cap, b"separation") if cap < MAX_SPEED_MPS else (MAX_SPEED_MPS, b"max_speed")


class _Handoff:
    """Records to the writer process: one marshalled frame per `flush` (or per record)."""

    def __init__(self, args: argparse.Namespace) -> None:
        self.records: list[tuple[Any, ...]] = []
        self.per_record = args.handoff == "item"
        self.every_ns = 10_000_000 if args.handoff == "10ms" else 0
        self.next_ns = 0
        self.proc = subprocess.Popen(
            [sys.executable, WRITER, "write", "--log", args.log, "--chain", args.chain],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
        )
        assert self.proc.stdin is not None
        self.fd = self.proc.stdin.fileno()
        fcntl.fcntl(self.fd, fcntl.F_SETPIPE_SZ, 1 << 20)
        self.frames = 0

    def add(self, record: tuple[Any, ...]) -> None:
        if self.per_record:
            self._send([record])
        else:
            self.records.append(record)

    def flush(self, now_ns: int) -> None:
        if self.records and now_ns >= self.next_ns:
            self._send(self.records)
            self.records = []
            self.next_ns = now_ns + self.every_ns

    def _send(self, records: list[tuple[Any, ...]]) -> None:
        data = marshal.dumps(records)
        view = memoryview(HANDOFF.pack(len(data), len(records)) + data)
        while view:
            view = view[os.write(self.fd, view) :]
        self.frames += 1

    def close(self) -> dict[str, Any]:
        self.flush(1 << 62)
        out, _ = self.proc.communicate(timeout=60)
        return dict(json.loads(out.decode().strip().splitlines()[-1]), frames=self.frames)


def _json_parsers() -> tuple[Parser, Parser]:
    """json's C scanner, then type, length and finiteness checks in Python."""

    def pose_of(payload: bytes) -> tuple[int, list[float]] | None:
        try:
            m = _parse(payload)
            st, p = m["stamp_ns"], m["position_m"]
            ok = (
                type(st) is int
                and _vec(p, 3)
                and _vec(m["orientation_wxyz"], 4)
                and _vec(m["velocity_mps"], 3)
            )
        except (ValueError, KeyError, TypeError):
            return None
        return (st, p) if ok else None

    def cmd_of(payload: bytes) -> tuple[int, list[float]] | None:
        try:
            m = _parse(payload)
            st, v = m["stamp_ns"], m["velocity_mps"]
            ok = type(st) is int and _vec(v, 3)
        except (ValueError, KeyError, TypeError):
            return None
        return (st, v) if ok else None

    return pose_of, cmd_of


def _native_parsers() -> tuple[Parser, Parser]:
    """msgspec (`--parse native`, the only import beyond the standard library and zenoh): the
    same checks, typed schemas decoded in C. A bound of ±1e300 refuses what overflowed to inf."""
    from typing import Annotated

    import msgspec

    finite = Annotated[float, msgspec.Meta(ge=-1e300, le=1e300)]

    vec3, quat = tuple[finite, finite, finite], tuple[finite, finite, finite, finite]
    pose_msg = msgspec.defstruct(  # built at run time: this module's annotations are strings
        "PoseMsg",
        [("stamp_ns", int), ("position_m", vec3), ("orientation_wxyz", quat),
         ("velocity_mps", vec3)],
    )  # fmt: skip
    cmd_msg = msgspec.defstruct("CmdMsg", [("stamp_ns", int), ("velocity_mps", vec3)])
    pose_dec: Any = msgspec.json.Decoder(pose_msg)  # Any: mypy cannot see defstruct's fields
    cmd_dec: Any = msgspec.json.Decoder(cmd_msg)
    refused = (msgspec.DecodeError, msgspec.ValidationError)

    def pose_of(payload: bytes) -> tuple[int, Any] | None:
        try:
            m = pose_dec.decode(payload)
        except refused:
            return None
        return m.stamp_ns, m.position_m

    def cmd_of(payload: bytes) -> tuple[int, Any] | None:
        try:
            m = cmd_dec.decode(payload)
        except refused:
            return None
        return m.stamp_ns, m.velocity_mps

    return pose_of, cmd_of


def minimal(args: argparse.Namespace) -> dict[str, Any]:
    n, upto = args.drones, args.upto
    pose_of, cmd_of = _native_parsers() if args.parse == "native" else _json_parsers()
    rec = _Handoff(args) if args.record else None  # started before the session opens: no fork after
    pose_ns, pose_p = [0] * n, [[0.0, 0.0, 0.0]] * n
    counts = collections.Counter[str]()
    with _session(args, listen=True) as s:
        puts, held = _outputs(s, args)
        cmd_at = {CMD.format(i=i): i for i in range(n)}
        pose_at = {POSE.format(i=i): i for i in range(n)}
        poses, cmds = _Input(s, "bench/*/pose", args), _Input(s, "bench/*/cmd_vel", args)
        _, a_ns, b_ns = _start()
        served = [0]
        writer_pid = rec.proc.pid if rec else 0
        marks = _window(
            a_ns,
            b_ns,
            lambda: (
                _cpu(),
                served[0],
                _main_thread_cpu_s(),
                _proc_cpu_s(writer_pid) if writer_pid else 0.0,
            ),
        )
        stop_ns = b_ns + int(DRAIN_S * 1e9)
        while (now := time.time_ns()) < stop_ns:
            got_p, got_c = poses.take(), cmds.take()
            for key, payload in got_p:
                i = pose_at.get(key)
                if i is None:
                    counts["unknown_key"] += 1
                    continue
                if rec:
                    rec.add((0, i, now, payload))
                if upto == "receive":
                    continue
                got = pose_of(payload)
                if got is None:
                    counts["pose_invalid"] += 1
                elif got[0] > pose_ns[i]:
                    pose_ns[i], pose_p[i] = got
            newest: dict[int, tuple[int, list[float]] | None] = {}
            for key, payload in got_c:
                i = cmd_at.get(key)
                if i is None:
                    counts["unknown_key"] += 1
                    continue
                if rec:
                    rec.add((1, i, now, payload))
                if upto == "receive":
                    puts[i](payload)
                    served[0] += 1
                    continue
                cmd = cmd_of(payload)
                if upto == "parse":
                    puts[i](payload)
                    served[0] += cmd is not None
                    continue
                newest[i] = cmd
            for i, cmd in newest.items():
                cap, out, ps = 0.0, (0.0, 0.0, 0.0), pose_ns[i]
                if cmd is None:
                    st, binding = 0, b"command_invalid"
                elif ps == 0:
                    st, binding = cmd[0], b"pose_missing"
                elif now - ps > POSE_TIMEOUT_NS:
                    st, binding = cmd[0], b"pose_stale"
                elif now - cmd[0] > CMD_TIMEOUT_NS:
                    st, binding = cmd[0], b"command_stale"
                else:
                    st, (vx, vy, vz) = cmd
                    cap, binding = _cap_mps(pose_p[i])
                    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
                    k = cap / speed if speed > cap else 1.0
                    out = (vx * k, vy * k, vz * k)
                    served[0] += 1
                counts[binding.decode()] += 1
                puts[i](LIMITED % (now, st, out[0], out[1], out[2], cap, binding))
                if rec:
                    rec.add((2, i, now, st, ps, cap, binding, out))
            if rec:
                rec.flush(now)
            if not got_p and not got_c:
                time.sleep(POLL_IDLE_S)
        del held
    (c0, n0, m0, w0), (c1, n1, m1, w1) = marks
    result: dict[str, Any] = {
        "handled": n1 - n0,
        "cpu_s": round(c1 - c0, 3),
        "main_thread_cpu_s": round(m1 - m0, 3),
    }
    result["bindings"] = dict(counts)
    if rec:
        result |= {"writer_cpu_s": round(w1 - w0, 3), "writer": rec.close()}
    return result


def send(args: argparse.Namespace) -> dict[str, Any]:
    n = args.drones
    cmd_keys, pose_keys = [CMD.format(i=i) for i in range(n)], [POSE.format(i=i) for i in range(n)]
    per_period = max(1, round(1.0 / args.rate / TICK_S))
    pose_every = max(1, round(args.rate / args.pose_rate))
    sent = sent_in_window = poses = 0
    with _session(args, listen=False) as s:
        put = s.put
        t0, a_ns, b_ns = _start()
        _sleep_until(t0)
        start, end = time.monotonic(), time.monotonic() + (b_ns - t0) / 1e9
        k = period = 0
        while (now := time.monotonic()) < end:
            if start + k * TICK_S > now:
                time.sleep(start + k * TICK_S - now)
            slot = k % per_period
            period += slot == 0
            with_pose = period % pose_every == 0
            for i in range(slot * n // per_period, (slot + 1) * n // per_period):
                st = time.time_ns()
                if with_pose:
                    put(
                        pose_keys[i],
                        b'{"stamp_ns":%d,"position_m":[%.1f,%.1f,1.3],"orientation_wxyz":[1,0,0,0],'
                        b'"velocity_mps":[0,0,0]}' % (st, i % 10 * 0.5, i // 10 % 10 * 0.5),
                    )
                    poses += 1
                put(cmd_keys[i], b'{"stamp_ns":%d,"velocity_mps":[1.0,0.5,0.0]}' % st)
                sent += 1
                sent_in_window += a_ns <= st < b_ns
            k += 1
        time.sleep(0.2)
    return {"sent": sent, "sent_in_window": sent_in_window, "sent_poses": poses}


def recv(args: argparse.Namespace) -> dict[str, Any]:
    got: list[tuple[int, bytes]] = []
    with _session(args, listen=False) as s:
        sub = s.declare_subscriber(
            "bench/*/cmd_vel_limited", lambda x: got.append((time.time_ns(), x.payload.to_bytes()))
        )
        _, a_ns, b_ns = _start()
        _sleep_until(b_ns + int(DRAIN_S * 1e9))
        del sub
    lat, hovers, served = [], 0, 0
    for t, payload in list(got):
        if not a_ns <= t < b_ns:
            continue
        m = json.loads(payload)
        if m.get("binding") in HOVERS:
            hovers += 1
            continue
        served += 1
        lat.append(t - m.get("cmd_stamp_ns", m["stamp_ns"]))
    lat.sort()

    def pct(q: float) -> float | None:
        return round(lat[min(len(lat) - 1, int(q * len(lat)))] * 1e-6, 2) if lat else None

    return {
        "received_served": served,
        "received_hovers": hovers,
        "p50_ms": pct(0.5),
        "p99_ms": pct(0.99),
    }


def steps(args: argparse.Namespace) -> dict[str, Any]:
    """µs per call of each of minimal's steps, in this process, without zenoh."""
    now = time.time_ns()
    cmd = b'{"stamp_ns":%d,"velocity_mps":[1.0,0.5,0.0]}' % now
    pose = (
        b'{"stamp_ns":%d,"position_m":[7.0,5.0,1.3],"orientation_wxyz":[1,0,0,0],"velocity_mps":[0,0,0]}'
        % now
    )
    m_c, m_p = json.loads(cmd), json.loads(pose)
    decision = (2, 7, now, now, now, 1.5, b"separation", (1.0, 0.5, 0.0))
    batch: list[tuple[Any, ...]] = [(1, i, now + i, cmd) for i in range(40)]
    batch += [(0, i, now + i, pose) for i in range(8)]
    batch += [
        (2, i, now + i, now, now, 1.5 + i, b"separation", (1.0 + i, 0.5, 0.0)) for i in range(40)
    ]
    body = marshal.dumps(decision)
    chunk = b"".join(
        FRAME.pack(len(marshal.dumps(r))) + marshal.dumps(r) + b"\0" * 32 for r in batch
    )
    cases = {
        "parse command (C scanner)": lambda: _parse(cmd),
        "parse pose (C scanner)": lambda: _parse(pose),
        "json.loads command, for comparison": lambda: json.loads(cmd),
        "validate command": lambda: type(m_c["stamp_ns"]) is int and _vec(m_c["velocity_mps"], 3),
        "validate pose": lambda: (
            _vec(m_p["position_m"], 3)
            and _vec(m_p["orientation_wxyz"], 4)
            and _vec(m_p["velocity_mps"], 3)
        ),
        "cap + clamp": lambda: (_cap_mps([7.0, 5.0, 1.3]), math.sqrt(1.25)),
        "encode limited": lambda: LIMITED % (now, now, 0.5, 0.25, 0.0, 1.5, b"separation"),
        "handoff: marshal per record (batch of 88)": lambda: marshal.dumps(batch),
        "writer: marshal.loads per record": lambda: marshal.loads(marshal.dumps(batch)),
        "writer: record + sha256 link": lambda: (
            FRAME.pack(len(body)) + body + hashlib.sha256(b"\0" * 32 + body).digest()
        ),
        "writer: zlib per record": lambda: zlib.compress(chunk, args.level),
    }
    per_call = {name: 1 for name in cases}
    per_call |= {
        k: len(batch) for k in cases if "batch" in k or "marshal.loads" in k or "zlib" in k
    }
    out = {}
    for name, fn in cases.items():
        number = 2000
        best = min(timeit.repeat(fn, number=number, repeat=args.repeat)) / number
        out[name] = round(best * 1e6 / per_call[name], 3)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("role", choices=("send", "recv", "relay", "minimal", "steps"))
    p.add_argument("--endpoint", default="tcp/127.0.0.1:7460")
    p.add_argument("--drones", type=int, default=100)
    p.add_argument("--rate", type=float, default=50.0, help="send: commands per drone per s")
    p.add_argument("--pose-rate", type=float, default=10.0, help="send: poses per drone per s")
    p.add_argument("--put", default="pub", choices=("pub", "str"))
    p.add_argument("--input", default="ring", choices=("ring", "callback"))
    p.add_argument("--handoff", default="iter", choices=("iter", "item", "10ms"))
    p.add_argument(
        "--upto",
        default="full",
        choices=("receive", "parse", "full"),
        help="minimal: stop after receiving (republish commands unchanged), after parsing and "
        "validating (the same), or do everything",
    )
    p.add_argument(
        "--parse",
        default="json",
        choices=("json", "native"),
        help="minimal: json's C scanner and checks in Python, or msgspec's typed decoding",
    )
    p.add_argument("--no-record", dest="record", action="store_false")
    p.add_argument("--log", default="floor.log", help="minimal: the writer's log file")
    p.add_argument(
        "--chain", default="record", choices=("record", "frame"), help="minimal: the writer's chain"
    )
    p.add_argument("--level", type=int, default=1, help="steps: zlib level, as the writer's")
    p.add_argument("--repeat", type=int, default=15, help="steps: best of")
    args = p.parse_args(argv)
    roles = {"send": send, "recv": recv, "relay": relay, "minimal": minimal, "steps": steps}
    result = roles[args.role](args)
    print(json.dumps(result), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
