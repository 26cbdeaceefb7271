"""`fleetsafe estop`: a facility safety input (door interlock, light curtain, fire alarm, a
button) turned into signed stops, with a heartbeat.

    fleetsafe estop --id door-1 --key-file door-1.key --fleet \
        --input file:/sys/class/gpio/gpio17/value
    fleetsafe estop --id curtain --key-file c.key --zone packing-station --config fleet.toml \
        --input tcp:0.0.0.0:9100 --timeout-ms 300
    fleetsafe estop --id panel --key-file p.key --fleet --trigger      # one stop, then exit

Inputs (read every `--poll-ms`):
- `file:PATH`: the file's stripped content; `--tripped-value` (default `1`) means tripped. A
  GPIO line read through sysfs is such a file. A file that cannot be read counts as tripped.
- `tcp:HOST:PORT`: the adapter listens; the contact device connects and sends lines, `0`
  (clear) or `1` (tripped). No connection, a closed one, or no line for `--timeout-ms`: tripped
  (a cut wire is a stop).
On each change from clear to tripped it publishes a stop of its scope, signed with its key.
Every `--heartbeat-ms` it publishes a signed heartbeat (`fleetsafe/stops/heartbeat/<id>`)
naming its scope, action, timeout and whether it is tripped. Shims and supervisors apply the
interlock's stop when the heartbeat says tripped, or when it is silent past `--timeout-ms`
(silence is not "clear"). Clearing the input releases nothing: the reset is an explicit
`fleetsafe release` by an operator (or `fleetsafe estop --release` where the holders grant this
interlock the release right).
"""

from __future__ import annotations

import argparse
import itertools
import socket
import time
from pathlib import Path
from typing import Any

from supervisor.arguments import UsageError, endpoint, identifier, input_file, number_in
from supervisor.stops import envelope as env
from supervisor.stops.console import _scope, _session, load_key
from supervisor.stops.latch import HOLD, LAND, Release, Scope, Stop


def add_arguments(parser: argparse.ArgumentParser) -> None:
    a = parser.add_argument
    a("--id", type=identifier, required=True, help="this interlock's id (its principal)")
    a("--key-file", type=input_file, required=True, help="this interlock's key (mode 600)")
    scope = parser.add_mutually_exclusive_group(required=True)
    scope.add_argument("--fleet", action="store_true", help="the interlock guards every drone")
    scope.add_argument("--zone", type=identifier, help="it guards a zone of the policy")
    scope.add_argument("--drone", type=identifier, help="it guards one drone")
    a("--config", type=input_file, help="fleet config whose policy names the zones")
    a("--policy", help="policy id or TOML path naming the zones (instead of --config)")
    a("--land", action="store_true", help="its stop lands the drones (default: hold)")
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--input", type=_input_spec, help="file:PATH or tcp:HOST:PORT")
    mode.add_argument("--trigger", action="store_true", help="send one stop and exit")
    mode.add_argument("--release", action="store_true", help="send one release and exit")
    a("--tripped-value", default="1", help="file input: the content that means tripped")
    a("--poll-ms", type=number_in(1.0, 1000.0), default=20.0, help="input read period")
    a("--heartbeat-ms", type=number_in(10.0, 10_000.0), default=100.0, help="heartbeat period")
    a(
        "--timeout-ms",
        type=number_in(20.0, 60_000.0),
        default=500.0,
        help="heartbeat silence after which the holders apply the stop (and TCP input silence)",
    )
    a("--reason", default="", help="recorded with the stop (default: the interlock and input)")
    a("--duration-s", type=number_in(0.0, low_open=True), help="stop after this long (tests)")
    a("--connect", type=endpoint, default="tcp/127.0.0.1:7447", help="zenoh endpoint")
    a("--zenoh-config", type=input_file, help="zenoh JSON5 file: TLS, user/password")


def _input_spec(text: str) -> tuple[str, str]:
    kind, sep, rest = text.partition(":")
    if not sep or kind not in ("file", "tcp") or not rest:
        raise argparse.ArgumentTypeError(f"{text!r}: file:PATH or tcp:HOST:PORT")
    if kind == "tcp":
        host, _, port = rest.rpartition(":")
        if not host or not port.isdigit() or not 0 < int(port) < 65536:
            raise argparse.ArgumentTypeError(f"{text!r}: tcp:HOST:PORT with a port 1-65535")
    return kind, rest


class FileInput:
    """A line read through a file (sysfs GPIO): tripped when it holds `tripped_value`."""

    def __init__(self, path: str, tripped_value: str) -> None:
        self.path = Path(path)
        self.tripped_value = tripped_value.strip()

    def tripped(self, now_ns: int) -> bool:
        try:
            return self.path.read_text().strip() == self.tripped_value
        except (OSError, UnicodeDecodeError):
            return True  # cannot read the input: tripped

    def close(self) -> None:
        return None


class TcpInput:
    """A contact over TCP: lines `0`/`1` from one connected device; no line for `timeout_ns`,
    no connection or a closed one is tripped."""

    def __init__(self, address: str, timeout_ns: int) -> None:
        host, _, port = address.rpartition(":")
        self.server = socket.create_server((host, int(port)))
        self.server.setblocking(False)
        self.conn: socket.socket | None = None
        self.buffer = b""
        self.state = True
        self.last_line_ns: int | None = None
        self.timeout_ns = timeout_ns

    def tripped(self, now_ns: int) -> bool:
        if self.conn is None:
            try:
                self.conn, _ = self.server.accept()
                self.conn.setblocking(False)
                self.last_line_ns = now_ns
            except BlockingIOError:
                return True
        try:
            data = self.conn.recv(4096)
            if not data:  # closed by the device
                self._drop()
                return True
            self.buffer += data
        except BlockingIOError:
            pass
        except OSError:
            self._drop()
            return True
        *lines, self.buffer = self.buffer.split(b"\n")
        for line in lines:
            text = line.strip()
            if text in (b"0", b"1"):
                self.state, self.last_line_ns = text == b"1", now_ns
        if self.last_line_ns is None or now_ns - self.last_line_ns > self.timeout_ns:
            return True
        return self.state

    def _drop(self) -> None:
        if self.conn is not None:
            self.conn.close()
        self.conn, self.buffer, self.state = None, b"", True

    def close(self) -> None:
        self._drop()
        self.server.close()


def run(args: argparse.Namespace) -> int:
    key = load_key(str(args.key_file))
    if args.zone and args.config is None and args.policy is None:
        raise UsageError("--zone: give --config (its policy names the zones) or --policy")
    scope = _scope(args, geometry=True)
    action = LAND if args.land else HOLD
    seq = itertools.count(time.time_ns())
    if args.input is None:
        return _once(args, key, scope, action, seq)
    kind, where = args.input
    timeout_ns = round(args.timeout_ms * 1e6)
    source: FileInput | TcpInput = (
        FileInput(where, args.tripped_value) if kind == "file" else TcpInput(where, timeout_ns)
    )
    reason = args.reason or f"interlock {args.id}: input {kind}:{where} tripped"
    with _session(args) as session:
        try:
            _loop(args, session, source, key, scope, action, timeout_ns, reason, seq)
        except KeyboardInterrupt:
            pass
        finally:
            source.close()
    return 0


def _loop(
    args: argparse.Namespace, session: Any, source: FileInput | TcpInput, key: bytes,
    scope: Scope, action: str, timeout_ns: int, reason: str, seq: itertools.count[int],
) -> None:  # fmt: skip
    hb_key = env.heartbeat_key(args.id)
    poll_s, hb_ns = args.poll_ms / 1e3, round(args.heartbeat_ms * 1e6)
    end = None if args.duration_s is None else time.monotonic() + args.duration_s
    was_tripped = hb_tripped = False
    next_hb = 0
    print(
        f"fleetsafe estop: {args.id} guards {scope.label} ({action}); "
        f"heartbeat {args.heartbeat_ms:g} ms, timeout {args.timeout_ms:g} ms",
        flush=True,
    )
    while end is None or time.monotonic() < end:
        now = time.monotonic_ns()
        tripped = source.tripped(now)
        if tripped and not was_tripped:
            wall = time.time_ns()
            stop = Stop(f"{args.id}-{wall}", scope, action, reason, args.id, wall)
            session.put(env.STOP_KEY, env.seal(env.stop_body(stop, next(seq)), key, env.STOP_KEY))
            print(f"fleetsafe estop: tripped: sent stop {stop.stop_id}", flush=True)
        elif was_tripped and not tripped:
            print("fleetsafe estop: input clear (the stop stays until released)", flush=True)
        was_tripped = tripped
        if now >= next_hb or tripped != hb_tripped:  # due, or the input changed
            hb_tripped = tripped
            hb = env.Heartbeat(args.id, scope, action, timeout_ns, tripped, next(seq),
                               time.time_ns())  # fmt: skip
            session.put(hb_key, env.seal(env.heartbeat_body(hb), key, hb_key))
            next_hb = now + hb_ns
        time.sleep(poll_s)


def _once(
    args: argparse.Namespace, key: bytes, scope: Scope, action: str, seq: itertools.count[int]
) -> int:
    wall = time.time_ns()
    reason = args.reason or f"interlock {args.id}: command-line trigger"
    if args.trigger:
        stop = Stop(f"{args.id}-{wall}", scope, action, reason, args.id, wall)
        payload, key_expr = (
            env.seal(env.stop_body(stop, next(seq)), key, env.STOP_KEY),
            env.STOP_KEY,
        )
    else:
        rel = Release(scope, reason or "reset", args.id, wall)
        payload = env.seal(env.release_body(rel, next(seq)), key, env.RELEASE_KEY)
        key_expr = env.RELEASE_KEY
    with _session(args) as session:
        session.put(key_expr, payload)
        time.sleep(0.2)  # let zenoh deliver before the session closes
    print(f"fleetsafe estop: sent {'stop' if args.trigger else 'release'} of {scope.label}")
    return 0
