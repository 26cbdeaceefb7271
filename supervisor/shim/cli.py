"""`fleetsafe shim`: run the drone-side watchdog beside the autopilot.

Exit status: 0 after a clean stop (SIGINT, SIGTERM or --duration-s), 2 on a configuration or key
error. On stop it commands one last hover, prints the final status JSON on stdout and closes the
zenoh session.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import signal
import sys
import time
from types import FrameType

import zenoh

from supervisor.arguments import require_extra
from supervisor.shim import keys as keyfiles
from supervisor.shim.autopilot import Autopilot, SimAdapter, sim_setpoint_key
from supervisor.shim.config import ShimSettings, from_args
from supervisor.shim.config import add_arguments as _add_arguments
from supervisor.shim.node import ShimNode
from supervisor.shim.stop_obey import ShimStops
from supervisor.shim.watchdog import Watchdog
from supervisor.stops import envelope as stop_env
from supervisor.stops.guard import InterlockConfig, StopGuard
from supervisor.stops.latch import DRONE, FLEET, Scope
from supervisor.zenoh_session import open_session

log = logging.getLogger("fleetsafe.shim")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    _add_arguments(parser)


def _autopilot(
    settings: ShimSettings, session: zenoh.Session, vehicle: zenoh.Session | None
) -> Autopilot:
    if settings.autopilot == "px4-zenoh":
        from supervisor.shim.px4_zenoh import Px4ZenohAdapter

        assert vehicle is not None
        return Px4ZenohAdapter(
            settings.drone_id,
            session,
            vehicle,
            domain_id=settings.px4_domain_id,
            namespace=settings.px4_namespace,
            world_yaw_rad=settings.world_yaw_rad,
            fleet_loss_ms=settings.fleet_loss_ms,
            discovery_s=settings.px4_discovery_s,
            trust_type_hashes=settings.px4_trust_type_hashes,
        )
    if settings.autopilot == "px4":
        from supervisor.shim.px4 import Px4Adapter

        return Px4Adapter(
            settings.mavlink,
            baud=settings.mavlink_baud,
            target_system=settings.target_system,
            world_yaw_rad=settings.world_yaw_rad,
        )
    publisher = session.declare_publisher(sim_setpoint_key(settings.drone_id))
    return SimAdapter(settings.drone_id, publisher.put, time.time_ns)


def _stops(settings: ShimSettings, drone_keys: list[bytes] | None) -> ShimStops | None:
    """The shim's own stop guard, when operator keys are configured (None otherwise)."""
    if not settings.operators:
        return None
    principals: dict[str, stop_env.Principal] = {}
    for op_id, path, release in settings.operators:
        key = keyfiles.load_key(path, allow_open_permissions=settings.allow_open_key_permissions)
        if drone_keys and key in drone_keys:
            raise ValueError(f"operator {op_id}: {path} holds a drone key; keep them apart")
        prev = principals.get(op_id)
        keys = (prev.keys if prev else ()) + (key,)
        principals[op_id] = stop_env.Principal(
            op_id, keys, release and (prev is None or prev.may_release)
        )
    interlocks = []
    for il in settings.interlocks:
        if il["id"] not in principals:
            raise ValueError(f"interlock {il['id']}: no key (add it to operators, release=false)")
        kind = il.get("scope", FLEET)
        scope = Scope(FLEET) if kind == FLEET else Scope(DRONE, settings.drone_id)
        timeout_ns = round(float(il.get("timeout_ms", 500)) * 1e6)
        interlocks.append(InterlockConfig(il["id"], scope, il.get("action", "hold"), timeout_ns))
    verifier = stop_env.Verifier(principals, max_age_ns=round(settings.release_max_age_ms * 1e6))
    guard = StopGuard(verifier, interlocks, now_ns=time.monotonic_ns())
    return ShimStops(settings.drone_id, guard, land_speed_mps=settings.land_speed_mps)


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(
        level=logging.DEBUG
        if args.verbose > 1
        else logging.INFO
        if args.verbose
        else logging.WARNING,
        format="%(asctime)s %(name)s %(levelname)s %(message)s",
        stream=sys.stderr,
    )
    try:
        settings = from_args(args)
        if settings.autopilot == "px4":
            require_extra("pymavlink", "px4", "--autopilot px4")
        keys = (
            keyfiles.load_keys(
                settings.key_files, allow_open_permissions=settings.allow_open_key_permissions
            )
            if settings.key_files
            else None
        )
        watchdog = Watchdog(settings.drone_id, keys, settings.watchdog_config())
        stops = _stops(settings, keys)
    except (ValueError, OSError) as exc:
        print(f"fleetsafe shim: {exc}", file=sys.stderr)
        return 2
    if keys is None:
        log.warning("authentication is OFF (--insecure-no-auth): unsealed commands are obeyed")
    if stops is None:
        log.warning("no operator keys: this shim obeys no operator stop of its own")
    # px4-zenoh: a second session, to the vehicle's own router (PX4's keys name no vehicle)
    vehicle_session = (
        open_session(settings.vehicle_zenoh.config())
        if settings.autopilot == "px4-zenoh"
        else contextlib.nullcontext(None)
    )
    with open_session(settings.zenoh.config()) as session, vehicle_session as vehicle:
        autopilot = _autopilot(settings, session, vehicle)
        node = ShimNode(
            session,
            watchdog,
            autopilot,
            tick_hz=settings.tick_hz,
            status_period_s=settings.status_period_s,
            stops=stops,
        )

        def _stop(signum: int, frame: FrameType | None) -> None:
            node.request_stop()

        signal.signal(signal.SIGINT, _stop)
        signal.signal(signal.SIGTERM, _stop)
        log.info(
            "shim for %s: ttl %.0f ms, tick %.0f Hz, autopilot %s",
            settings.drone_id,
            settings.ttl_ms,
            settings.tick_hz,
            settings.autopilot,
        )
        try:
            status = node.run(settings.duration_s)
            # the final status before the sessions close: closing them waits for zenoh, and
            # whoever reads this (a service manager, a test) should not wait for that too
            print(json.dumps(status, sort_keys=True), flush=True)
        finally:
            node.close()
    return 0
