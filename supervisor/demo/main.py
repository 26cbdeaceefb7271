"""`fleetsafe demo`: governed vs ungoverned, the paper's validation scenario, one invocation.

The supervisor runs in its own process (`fleetsafe run` on a generated fleet config, on a free
loopback port); the simulated drones and the person detector join it over zenoh as clients.
The same mission is then flown ungoverned (commands applied directly, no supervisor) for the
throughput ratio. Both runs are scored on ground truth by `metrics.Evaluator`.

With `--connect ENDPOINT` the simulated fleet flies against a supervisor that is already running
there instead (`fleetsafe run --config FLEET --record logs/`): the drones, the detector (the first
source), the airframe and the policy are taken from that fleet config (`--config`, default the
embedded one), so the supervisor's own log has traffic to audit.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import zenoh

from profiles import loading
from supervisor.arguments import (
    UsageError,
    endpoint,
    input_file,
    number_in,
    output_dir,
    principal_key,
)
from supervisor.core.capmodel import CapModel
from supervisor.demo.fleet import Actuate, Progress, ZenohFleet, direct, fly
from supervisor.demo.metrics import Evaluator, Summary
from supervisor.demo.mission import ForceField
from supervisor.demo.scenario import Scenario
from supervisor.demo.stop_inject import StopInjector
from supervisor.service.config import FleetConfig, load_config, parse_config
from supervisor.service.process import SupervisorProcess, client_config, free_port
from supervisor.shim.keys import load_key, write_key_file
from supervisor.wire import keys
from supervisor.zenoh_session import open_session

SOURCE_ID = "detector"
DEMO_OPERATOR = "demo-operator"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--duration-s",
        "--duration",  # the old spelling, kept for scripts
        dest="duration",
        type=number_in(0.0, 3600.0, low_open=True),
        default=20.0,
        help="seconds per run, governed and then ungoverned (--duration: the old spelling)",
    )
    parser.add_argument(
        "--drones", type=number_in(1, 200, integer=True), default=6, help="fleet size"
    )
    parser.add_argument(
        "--people", type=number_in(0, 50, integer=True), default=3, help="walking people"
    )
    parser.add_argument(
        "--airframe", default="cognifly-carbon", help="airframe profile id or TOML path"
    )
    parser.add_argument("--policy", default="default", help="policy id or TOML path")
    parser.add_argument(
        "--cruise-mps",
        "--cruise",  # the old spelling, kept for scripts
        dest="cruise",
        type=number_in(0.0, low_open=True),
        default=8.0,
        help="cruise speed, at most the airframe's v_max (--cruise: the old spelling)",
    )
    parser.add_argument(
        "--record", type=output_dir, metavar="DIR", help="record MCAP logs to DIR (created)"
    )
    parser.add_argument(
        "--connect",
        type=endpoint,
        metavar="ENDPOINT",
        help="fly against the supervisor already running there (default: start one)",
    )
    parser.add_argument(
        "--config",
        type=input_file,
        help="with --connect: the fleet config that supervisor runs (default: the embedded one)",
    )
    parser.add_argument(
        "--stop-at-s",
        type=number_in(0.0),
        metavar="T",
        help="inject a signed fleet stop T s into the governed run; report how long until "
        "every drone held",
    )
    parser.add_argument(
        "--stop-action", choices=["hold", "land"], default="hold", help="of the injected stop"
    )
    parser.add_argument(
        "--release-after-s",
        type=number_in(0.0, low_open=True),
        metavar="T",
        help="release the injected stop T s after it (default: held to the end)",
    )
    parser.add_argument(
        "--operator-key",
        type=principal_key,
        metavar="ID=PATH",
        help="with --connect and --stop-at-s: an operator key that supervisor trusts",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress lines")


def fleet_config(
    args: argparse.Namespace, port: int, operator_key: Path | None = None
) -> FleetConfig:
    data: dict[str, object] = {
        "supervisor_id": "demo",
        "policy": str(args.policy),
        "drones": [{"id": f"d{k + 1}", "airframe": str(args.airframe)} for k in range(args.drones)],
        "sources": [{"id": SOURCE_ID, "timeout_s": 0.5}],
        "zenoh": {"mode": "peer", "listen": [f"tcp/127.0.0.1:{port}"]},
    }
    if args.record is not None:
        data["recording"] = {"directory": str(args.record)}
    if operator_key is not None:
        data["stops"] = {"operators": [{"id": DEMO_OPERATOR, "key_file": str(operator_key)}]}
    return parse_config(data, "<demo>")


def _operator(
    args: argparse.Namespace, stack: contextlib.ExitStack
) -> tuple[tuple[str, bytes] | None, Path | None]:
    """The operator that signs the injected stop: --operator-key, or a key made for this run."""
    if args.stop_at_s is None:
        if args.operator_key or args.release_after_s is not None:
            raise UsageError("--operator-key and --release-after-s go with --stop-at-s")
        return None, None
    if args.operator_key is not None:
        op_id, path = args.operator_key
        return (op_id, load_key(path)), None
    if args.connect:
        raise UsageError("--stop-at-s with --connect: give --operator-key ID=PATH that the "
                         "supervisor trusts (its [stops] operators)")  # fmt: skip
    path = Path(stack.enter_context(tempfile.TemporaryDirectory())) / "demo-operator.key"
    key = os.urandom(32)
    write_key_file(path, key)
    return (DEMO_OPERATOR, key), path


def external_config(args: argparse.Namespace) -> FleetConfig:
    """The running supervisor's fleet config, with the demo's choices checked against it."""
    if args.record is not None:
        raise UsageError("--record: with --connect the supervisor records (run --record DIR)")
    config = load_config(args.config)
    origin = str(args.config or "<embedded fleet.toml>")
    if not config.drones or not config.sources:
        raise UsageError(f"{origin}: --connect needs at least one drone and one source")
    if len({d.airframe for d in config.drones}) > 1:
        raise UsageError(f"{origin}: --connect simulates one airframe; the drones name several")
    return config


def _open_client(endpoint_text: str, deadline: float) -> zenoh.Session | None:
    while True:
        try:
            return open_session(client_config(endpoint_text))
        except zenoh.ZError:  # not listening yet: `fleetsafe run ... &` may still be starting
            if time.monotonic() > deadline:
                return None
            time.sleep(0.2)


def _answers(session: zenoh.Session, supervisor_id: str, deadline: float) -> bool:
    while time.monotonic() < deadline:
        if any(r.ok is not None for r in session.get(keys.status(supervisor_id), timeout=0.5)):
            return True
        time.sleep(0.2)
    return False


@contextlib.contextmanager
def external_session(endpoint_text: str, config: FleetConfig) -> Iterator[zenoh.Session]:
    """A client session to a running supervisor, once its status queryable answers (20 s)."""
    deadline = time.monotonic() + 20.0
    session = _open_client(endpoint_text, deadline)
    if session is None or not _answers(session, config.supervisor_id, deadline):
        if session is not None:
            session.close()
        raise UsageError(
            f"--connect {endpoint_text}: no supervisor {config.supervisor_id!r} answers there "
            "within 20 s (is `fleetsafe run --config ...` running?)"
        )
    with session:
        yield session


def _progress(label: str, quiet: bool) -> Progress:
    def show(t_s: float, mission: ForceField, ev: Evaluator) -> None:
        if quiet:
            return
        s = ev.summary
        print(
            f"  [{label}] t={t_s:5.1f} s  crossings={int(mission.crossings.sum()):3d}  "
            f"closest person {s.min_distance_m:5.2f} m  max speed {s.max_speed_mps:4.1f} m/s",
            flush=True,
        )

    return show


def _line(name: str, g: str, u: str) -> str:
    return f"  {name:<44} {g:>14} {u:>14}"


def report(g: Summary, u: Summary, collab_m: float, margin_m: float, recorded: str) -> str:
    ratio = f"{g.crossings_per_min / u.crossings_per_min:.2f}" if u.crossings_per_min > 0 else "n/a"

    def force(s: Summary) -> str:
        if s.worst_ratio == 0.0:
            return "none possible"
        return f"{s.worst_force_n:.0f}/{s.worst_force_limit_n:.0f} N"

    lines = [
        "",
        _line("", "governed", "ungoverned"),
        _line("crossings per minute", f"{g.crossings_per_min:.1f}", f"{u.crossings_per_min:.1f}"),
        _line("worst predicted contact force / limit", force(g), force(u)),
        _line(
            "  (impact speed, body region)",
            f"{g.worst_force_speed_mps:.2f} m/s {g.worst_force_region}",
            f"{u.worst_force_speed_mps:.2f} m/s {u.worst_force_region}",
        ),
        _line(
            "  worst force as a fraction of the limit",
            f"{g.worst_ratio:.2f}",
            f"{u.worst_ratio:.2f}",
        ),
        _line(
            f"time inside collaborative radii ({collab_m:.1f} m), drone-s",
            f"{g.collab_time_s:.1f}",
            f"{u.collab_time_s:.1f}",
        ),
        _line(
            f"within reach ({margin_m:g} m): worst force / limit, drone-s",
            f"{g.reach_ratio:.2f} ({g.reach_time_s:.1f} s)",
            f"{u.reach_ratio:.2f} ({u.reach_time_s:.1f} s)",
        ),
        _line(
            "time contact was possible, drone-s",
            f"{g.contact_possible_s:.2f}",
            f"{u.contact_possible_s:.2f}",
        ),
        _line(
            "closest approach to a person, m", f"{g.min_distance_m:.2f}", f"{u.min_distance_m:.2f}"
        ),
        "",
        f"  throughput governed / ungoverned: {ratio}",
        f"  governed: {g.force_check.describe()}",
        f"  ungoverned: worst force {max(u.worst_ratio, u.reach_ratio):.2f} of the limit",
        f"  recorded: {recorded}",
    ]
    return "\n".join(lines)


def _recorded(directory: Path | None) -> str:
    if directory is None:
        return "nothing (pass --record DIR to write MCAP compliance logs)"
    files = sorted(p for p in directory.rglob("*") if p.is_file()) if directory.exists() else []
    if not files:
        return f"nothing found in {directory} (is supervisor.recording installed?)"
    size = sum(p.stat().st_size for p in files)
    return f"{len(files)} file(s), {size / 1024:.0f} KiB in {directory}: " + ", ".join(
        p.name for p in files[:4]
    )


def _audit_line(directory: Path) -> str:
    """The recorded log's audit, with the same "force limit met" as the lines above."""
    from replay.audit.exposure import force_check
    from replay.audit.run import AuditOptions, audit_logs

    result = audit_logs([directory], AuditOptions(chain_process=False))
    check = force_check(result.report["exposure"])
    return f"  audit of the recorded log: {result.verdict}; {check.describe()}"


def run(args: argparse.Namespace) -> int:
    external = external_config(args) if args.connect else None
    if external is not None:
        args.drones, args.airframe = len(external.drones), external.drones[0].airframe
        args.policy = external.policy
    s = Scenario(n_drones=args.drones, n_people=args.people, cruise_mps=args.cruise)
    airframe = loading.load_airframe(args.airframe)
    if args.cruise > airframe.max_speed_mps:
        raise UsageError(
            f"--cruise-mps {args.cruise:g}: above {airframe.id}'s v_max "
            f"({airframe.max_speed_mps:g} m/s)"
        )
    regions = loading.load_body_regions()
    policy = loading.load_policy(args.policy, regions)
    model = CapModel([airframe], regions, policy)
    port = free_port()
    keys_stack = contextlib.ExitStack()
    operator, operator_path = _operator(args, keys_stack)
    config = external or fleet_config(args, port, operator_path)
    source_id = config.sources[0].id if external is not None else SOURCE_ID
    print(
        f"fleetsafe demo: {s.n_drones} × {airframe.id} (a = {airframe.max_decel_mps2:g} m/s², "
        f"cruise {s.cruise_mps:g} m/s), {s.n_people} people, detector {s.detector_hz:g} Hz, "
        f"policy {policy.id}; {args.duration:g} s governed + {args.duration:g} s ungoverned",
        flush=True,
    )
    governed = Evaluator(model, s.n_drones, s.cruise_mps, s.person_height_m)
    t0 = time.monotonic()
    injector: StopInjector | None = None
    with keys_stack, contextlib.ExitStack() as stack:
        if external is not None:
            session = stack.enter_context(external_session(args.connect, external))
            where = f"{args.connect} ({config.supervisor_id})"
        else:
            sp = stack.enter_context(SupervisorProcess(config))
            session = stack.enter_context(sp.open_client())
            where = f"tcp/127.0.0.1:{port}"
        print(f"  supervisor up on {where} after {time.monotonic() - t0:.1f} s", flush=True)
        zf = ZenohFleet(session, s, [d.id for d in config.drones], source_id)
        actuate: Actuate = zf.actuate
        if operator is not None:
            injector = StopInjector(session, zf.actuate, operator, args.stop_at_s,
                                    args.stop_action, args.release_after_s)  # fmt: skip
            actuate = injector
        try:
            g_mission = fly(
                s,
                args.duration,
                actuate,
                governed,
                airframe.max_decel_mps2,
                airframe.max_speed_mps,
                realtime=True,
                progress=_progress("governed", args.quiet),
            )
        finally:
            zf.close()
        bindings = dict(zf.bindings.most_common())
    governed.summary.crossings = int(g_mission.crossings.sum())
    ungoverned = Evaluator(model, s.n_drones, s.cruise_mps, s.person_height_m)
    u_mission = fly(
        s,
        args.duration,
        direct,
        ungoverned,
        airframe.max_decel_mps2,
        airframe.max_speed_mps,
        realtime=False,
    )
    ungoverned.summary.crossings = int(u_mission.crossings.sum())
    print(f"  limited commands received: {sum(bindings.values())}, by binding: {bindings}")
    if injector is not None:
        print(injector.describe())
    print(
        report(
            governed.summary,
            ungoverned.summary,
            governed.collab_radius_m,
            policy.margin_m,
            f"by the supervisor at {args.connect}, if it runs with --record"
            if external is not None
            else _recorded(args.record),
        )
    )
    if args.record is not None:
        print(_audit_line(args.record))
    if sum(bindings.values()) == 0:
        print("fleetsafe demo: no limited command came back from the supervisor", file=sys.stderr)
        return 1
    return 0
