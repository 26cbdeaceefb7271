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
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import tomli_w
import zenoh

from profiles import loading
from profiles.models import AirframeProfile, Policy
from supervisor.arguments import UsageError, endpoint, input_file, number_in, output_dir
from supervisor.core.capmodel import CapModel
from supervisor.demo.fleet import Progress, ZenohFleet, direct, fly
from supervisor.demo.metrics import Evaluator, Summary
from supervisor.demo.mission import ForceField
from supervisor.demo.report import report
from supervisor.demo.scenario import Scenario
from supervisor.service.config import FleetConfig, load_config, parse_config
from supervisor.service.process import SupervisorProcess, client_config, free_port
from supervisor.wire import keys
from supervisor.zenoh_session import open_session

SOURCE_ID = "detector"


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
        "--separation",
        choices=("both", "speed", "closing"),
        default="both",
        help="the separation model(s) to govern with, each in its own governed run beside the "
        "one ungoverned run (default both; with --connect, the supervisor's policy decides)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress lines")


def fleet_config(
    args: argparse.Namespace, port: int, policy: str | None = None, record: Path | None = None
) -> FleetConfig:
    data: dict[str, object] = {
        "supervisor_id": "demo",
        "policy": policy or str(args.policy),
        "drones": [{"id": f"d{k + 1}", "airframe": str(args.airframe)} for k in range(args.drones)],
        "sources": [{"id": SOURCE_ID, "timeout_s": 0.5}],
        "zenoh": {"mode": "peer", "listen": [f"tcp/127.0.0.1:{port}"]},
    }
    record = record or args.record
    if record is not None:
        data["recording"] = {"directory": str(record)}
    return parse_config(data, "<demo>")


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


def _policy_file(policy: Policy, directory: Path) -> Path:
    """The policy as a TOML file for the supervisor process to load."""
    path = directory / f"{policy.id}.toml"
    path.write_text(tomli_w.dumps(policy.model_dump(mode="json", exclude_none=True)))
    return path


def _with_separation(policy: Policy, separation: str) -> Policy:
    if policy.separation == separation:
        return policy
    data = {**policy.model_dump(mode="json", exclude_none=True), "separation": separation}
    data["id"] = f"{policy.id}-{separation}"
    return Policy.model_validate(data)


def _governed(
    args: argparse.Namespace,
    s: Scenario,
    airframe: AirframeProfile,
    model: CapModel,
    config: FleetConfig,
    external: FleetConfig | None,
    label: str,
) -> tuple[Evaluator, dict[str, int]]:
    """One governed run through a supervisor (started here, or the one at --connect)."""
    source_id = config.sources[0].id if external is not None else SOURCE_ID
    governed = Evaluator(model, s.n_drones, s.cruise_mps, s.person_height_m)
    t0 = time.monotonic()
    with contextlib.ExitStack() as stack:
        if external is not None:
            session = stack.enter_context(external_session(args.connect, external))
            where = f"{args.connect} ({config.supervisor_id})"
        else:
            sp = stack.enter_context(SupervisorProcess(config))
            session = stack.enter_context(sp.open_client())
            where = f"tcp/127.0.0.1:{sp.config.zenoh.listen[0].split(':')[-1]}"
        print(
            f"  [{label}] supervisor up on {where} after {time.monotonic() - t0:.1f} s", flush=True
        )
        zf = ZenohFleet(session, s, [d.id for d in config.drones], source_id)
        try:
            g_mission = fly(
                s,
                args.duration,
                zf.actuate,
                governed,
                airframe.max_decel_mps2,
                airframe.max_speed_mps,
                realtime=True,
                progress=_progress(label, args.quiet),
            )
        finally:
            zf.close()
        bindings = dict(zf.bindings.most_common())
    governed.summary.crossings = int(g_mission.crossings.sum())
    return governed, bindings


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
    if external is not None:
        models = [policy.separation]
    else:
        models = ["speed", "closing"] if args.separation == "both" else [args.separation]
    print(
        f"fleetsafe demo: {s.n_drones} × {airframe.id} (a = {airframe.max_decel_mps2:g} m/s², "
        f"cruise {s.cruise_mps:g} m/s), {s.n_people} people, detector {s.detector_hz:g} Hz, "
        f"policy {policy.id}, separation {' and '.join(models)}; {args.duration:g} s governed "
        f"per model + {args.duration:g} s ungoverned",
        flush=True,
    )
    runs: list[tuple[str, Summary]] = []
    recorded: list[str] = []
    audits: list[str] = []
    failed = False
    with tempfile.TemporaryDirectory(prefix="fleetsafe-demo-") as tmp:
        for sep in models:
            pol = _with_separation(policy, sep)
            try:
                model = CapModel([airframe], regions, pol)
            except ValueError as exc:
                raise UsageError(f"--separation {sep}: {exc}") from None
            record = args.record
            if record is not None and len(models) > 1:
                record = record / sep
            config = external or fleet_config(
                args, free_port(), str(_policy_file(pol, Path(tmp))), record
            )
            governed, bindings = _governed(args, s, airframe, model, config, external, sep)
            print(
                f"  [{sep}] limited commands received: {sum(bindings.values())}, "
                f"by binding: {bindings}"
            )
            failed |= sum(bindings.values()) == 0
            runs.append((sep, governed.summary))
            if external is not None:
                recorded.append(f"by the supervisor at {args.connect}, if it runs with --record")
            else:
                recorded.append(f"{sep} model: {_recorded(record)}")
            if record is not None:
                audits.append(f"{_audit_line(record)} ({sep} model)")
        last_model = model
    ungoverned = Evaluator(last_model, s.n_drones, s.cruise_mps, s.person_height_m)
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
    collab = Evaluator(last_model, 1, s.cruise_mps, s.person_height_m).collab_radius_m
    print(report(runs, ungoverned.summary, collab, policy.margin_m, recorded))
    for line in audits:
        print(line)
    if failed:
        print("fleetsafe demo: no limited command came back from the supervisor", file=sys.stderr)
        return 1
    return 0
