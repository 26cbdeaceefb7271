"""`fleetsafe run [--config FILE]`: the supervisor service until SIGINT or SIGTERM."""

from __future__ import annotations

import argparse
import importlib
import logging
import sys

import zenoh

from profiles.loading import ProfileError
from supervisor.arguments import endpoint, input_file, output_dir
from supervisor.service import setup
from supervisor.service.config import ConfigError, FleetConfig, load_config
from supervisor.service.signals import stop_event_on_signals, wait_for_stop
from supervisor.service.sink import DecisionSink, NullSink
from supervisor.service.supervisor import Supervisor
from supervisor.service.zenoh_transport import ZenohTransport

log = logging.getLogger("fleetsafe.service")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config", type=input_file, help="fleet config TOML (default: the embedded one)"
    )
    parser.add_argument(
        "--listen",
        action="append",
        type=endpoint,
        metavar="ENDPOINT",
        help="zenoh endpoint to listen on, replacing the config's; repeatable",
    )
    parser.add_argument(
        "--connect",
        action="append",
        type=endpoint,
        metavar="ENDPOINT",
        help="zenoh endpoint to connect to, replacing the config's; repeatable",
    )
    parser.add_argument(
        "--record",
        type=output_dir,
        metavar="DIR",
        help="write MCAP logs to DIR (created if missing; default: the config's [recording])",
    )
    parser.add_argument(
        "--rerun", action="store_true", help="serve a live rerun view (gRPC; prints its URL)"
    )
    parser.add_argument(
        "--log-level",
        default="INFO",
        type=str.upper,
        choices=("DEBUG", "INFO", "WARNING", "ERROR"),
        help="logging threshold",
    )


def open_sink(config: FleetConfig, loaded: setup.Loaded) -> DecisionSink:
    """The recorder when `[recording] directory` is set and supervisor.recording is installed."""
    if config.recording.directory is None:
        return NullSink()
    try:
        recording = importlib.import_module("supervisor.recording")
    except ModuleNotFoundError:
        log.warning("recording requested but supervisor.recording is not available")
        return NullSink()
    sink: DecisionSink = recording.open_sink(config, loaded)
    log.info("recording to %s", config.recording.directory)
    return sink


def check_key_files(config: FleetConfig, origin: str) -> None:
    """Every drone's signing key and every operator's key loads (exists, mode 600, long
    enough), and no operator key is a drone's, before anything starts."""
    from supervisor.shim.keys import KeyFileError, load_key

    drone_keys = set()
    for k, drone in enumerate(config.drones):
        if drone.key_file is not None:
            try:
                drone_keys.add(load_key(drone.key_file))
            except KeyFileError as exc:
                raise ConfigError(f"{origin}: drones[{k}].key_file: {exc}") from None
    for k, op in enumerate(config.stops.operators):
        where = f"{origin}: stops.operators[{k}].key_file"
        try:
            key = load_key(op.key_file)
        except KeyFileError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        if key in drone_keys:
            raise ConfigError(f"{where}: {op.key_file} holds a drone key; keep them apart")


def _overrides(config: FleetConfig, args: argparse.Namespace) -> FleetConfig:
    z = config.zenoh
    if args.listen:
        z = z.model_copy(update={"listen": tuple(args.listen)})
    if args.connect:
        z = z.model_copy(update={"connect": tuple(args.connect)})
    update: dict[str, object] = {"zenoh": z}
    if args.record is not None:
        update["recording"] = config.recording.model_copy(update={"directory": args.record})
    return config.model_copy(update=update)


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(
        level=getattr(logging, str(args.log_level).upper(), logging.INFO),
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    try:
        config = _overrides(load_config(args.config), args)
        check_key_files(config, str(args.config or "<embedded fleet.toml>"))
        loaded = setup.load_model(config)  # every force cap computed before serving
        sink = open_sink(config, loaded)
        if args.rerun:
            from replay.rerun_sink import RerunSink

            sink = RerunSink.serve(loaded.model, then=sink)
            print(f"fleetsafe: live rerun view at {sink.url}", flush=True)
    except (ConfigError, ProfileError, ValueError) as exc:
        print(f"fleetsafe run: {exc}", file=sys.stderr)
        return 2
    stop = stop_event_on_signals()
    try:
        transport = ZenohTransport(config.zenoh)
    except zenoh.ZError as exc:
        sink.close()
        from supervisor.cli import describe

        print(f"fleetsafe run: {describe(exc)}", file=sys.stderr)
        return 2
    sup: Supervisor | None = None
    try:
        sup = Supervisor(config, transport, sink=sink, loaded=loaded)
        sup.start()
        setup.freeze_startup_heap()
        print(
            f"fleetsafe: supervisor {config.supervisor_id} ready on "
            f"{', '.join(config.zenoh.listen) or 'no listener'} ({len(config.drones)} drones)",
            flush=True,
        )
        wait_for_stop(stop)
        log.info("stopping")
    finally:
        if sup is not None:
            sup.stop()  # the loop ends, then the sink finishes its files
        else:
            sink.close()
        transport.close()
        log.info("sink at exit: %s", sink.health())
    return 0
