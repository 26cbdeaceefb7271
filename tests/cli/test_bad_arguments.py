"""Every subcommand, given ordinary mistakes, as a user would type them: real `fleetsafe`
subprocesses. Each row must exit 2 with exactly one line on stderr that names the culprit, and
no traceback anywhere. A new subcommand joins the table (`test_every_subcommand_has_rows`)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from supervisor.benchmarks import BENCHMARKS
from supervisor.cli import COMMANDS
from supervisor.shim.keys import write_key_file

REPO = Path(__file__).resolve().parents[2]
SCENARIO = REPO / "tests" / "data" / "scenario.mcap"
CARBON = REPO / "profiles" / "data" / "airframes" / "cognifly-carbon.toml"
NO_PYMAVLINK = "import sys; sys.modules['pymavlink'] = None"  # find_spec() -> None: "missing"

# (arguments, the culprit stderr must name, optional Python run before the CLI). Each row runs in
# the `workspace` folder, which holds random.mcap (4 KiB of random bytes), zero.mcap (empty),
# a-directory/ and empty/ (no logs); placeholders: {scenario} the shipped log, {fleet} a good
# fleet config, {tmp} a scratch folder, and the broken files made by `workspace`.
ROWS: list[tuple[str, str, str]] = [
    # init
    ("init random.mcap", "random.mcap", ""),
    ("init {tmp}/site --drones 0", "--drones", ""),
    ("init {tmp}/site --bogus", "--bogus", ""),
    # run
    ("run --config /nonexistent.toml", "/nonexistent.toml", ""),
    ("run --config a-directory", "a-directory", ""),
    ("run --config random.mcap", "random.mcap", ""),
    ("run --config {bad_toml}", "not valid TOML", ""),
    ("run --config {rec_typo}", "recording.directry", ""),
    ("run --config {dup_ids}", "drones[2].id", ""),
    ("run --config {bad_endpoint}", "zenoh.listen[0]", ""),
    ("run --config {key_missing}", "drones[0].key_file", ""),
    ("run --config {key_open}", "mode 644", ""),
    ("run --config {key_short}", "at least 16", ""),
    ("run --config {op_key_open}", "stops.operators[0].key_file", ""),
    ("run --config {op_key_drone}", "holds a drone key", ""),
    ("run --config {interlock_unknown}", "stops.interlocks[0].id", ""),
    ("run --record /proc/nope", "/proc/nope", ""),
    ("run --record random.mcap", "random.mcap", ""),
    ("run --listen 127.0.0.1:7447", "--listen", ""),
    ("run --log-level LOUD", "--log-level", ""),
    # demo
    ("demo --airframe nosuch --duration 1", "cognifly-carbon", ""),
    ("demo --policy nosuch --duration 1", "paper-validation", ""),
    ("demo --airframe typo.toml --duration 1", "typo.toml", ""),
    ("demo --airframe {neg_mass} --duration 1", "mass_kg", ""),
    ("demo --drones 0", "--drones", ""),
    ("demo --people -1", "--people", ""),
    ("demo --duration 0", "--duration", ""),
    ("demo --duration -5", "--duration", ""),
    ("demo --cruise -1 --duration 1", "--cruise", ""),
    ("demo --cruise 50 --duration 1", "v_max", ""),
    ("demo --record /proc/nope", "/proc/nope", ""),
    ("demo --connect tcp/127.0.0.1:7447 --record {tmp}/logs", "--record", ""),
    ("demo --connect nowhere", "--connect", ""),
    # caps, profiles, profile
    ("caps --profile nosuch", "cognifly-carbon", ""),
    ("caps --policy nosuch", "paper-validation", ""),
    ("profiles --bogus", "--bogus", ""),
    ("profile build /nonexistent.toml", "/nonexistent.toml", ""),
    ("profile build a-directory", "a-directory", ""),
    ("profile build {bad_manifest}", "airframe.id", ""),
    ("profile build {bad_manifest} --confidence 2", "--confidence", ""),
    ("profile synth random.mcap", "random.mcap", ""),
    ("profile synth {tmp}/c --trials 0", "--trials", ""),
    ("profile nosuch", "nosuch", ""),
    # audit
    ("audit {scenario} --json /nonexistent/v.json", "/nonexistent", ""),
    ("audit {scenario} --html a-directory", "a-directory", ""),
    ("audit {scenario} --key-file /nonexistent.key", "/nonexistent.key", ""),
    ("audit {scenario} --tolerance-mps -1", "--tolerance-mps", ""),
    # fleet-audit
    ("fleet-audit {scenario} --json /nonexistent/f.json", "/nonexistent", ""),
    # test (scenario files)
    ("test /nonexistent.scenario.toml", "/nonexistent.scenario.toml", ""),
    ("test random.mcap", "not a scenario file", ""),
    ("test empty", "no *.scenario.toml file", ""),
    ("test", "no scenario given", ""),
    ("test --builtin --junit /nonexistent/j.xml", "/nonexistent", ""),
    ("test --builtin --record random.mcap", "random.mcap", ""),
    # replay, play, view
    ("replay {scenario} --show -1", "--show", ""),
    ("replay {scenario} --policy nosuch", "nosuch", ""),
    ("replay {scenario} --airframe bogus", "ID=PATH", ""),
    ("replay {scenario} --airframe cognifly-carbon=/nonexistent.toml", "/nonexistent.toml", ""),
    ("replay {scenario} --airframe dji-avata=" + str(CARBON), "not flown in the log", ""),
    ("replay {scenario} --regions /nonexistent.toml", "/nonexistent.toml", ""),
    ("replay {scenario} --config {dup_ids}", "drones[2].id", ""),
    ("replay {scenario} --against random.mcap", "random.mcap", ""),
    ("replay {scenario} --policy default --below x", "'x'", ""),
    ("replay {scenario} --policy default --html /nonexistent/w.html", "/nonexistent", ""),
    ("play /nonexistent.mcap", "/nonexistent.mcap", ""),
    ("play a-directory", "a-directory", ""),
    ("play {scenario} --rate 0", "--rate", ""),
    ("play {scenario} --connect bogus", "bogus", ""),
    ("play {scenario} --mode client --connect tcp/127.0.0.1:1", "tcp/127.0.0.1:1", ""),
    ("view random.mcap -o /nonexistent/x.rrd", "random.mcap", ""),
    ("view {scenario} -o /nonexistent/x.rrd", "/nonexistent", ""),
    ("view {scenario} -o a-directory", "a-directory", ""),
    ("view /nonexistent.mcap", "/nonexistent.mcap", ""),
    # shim
    ("shim --drone-id d1", "--key-file", ""),
    ("shim --drone-id d1 --key-file /nonexistent.key", "/nonexistent.key", ""),
    ("shim --drone-id d1 --key-file {open_key}", "mode 644", ""),
    ("shim --drone-id d1 --key-file {short_key}", "at least 16", ""),
    ("shim --drone-id d1 --insecure-no-auth --ttl-ms -1", "--ttl-ms", ""),
    ("shim --drone-id d1 --insecure-no-auth --connect bogus", "bogus", ""),
    (
        "shim --drone-id d1 --insecure-no-auth --autopilot px4",
        "pip install -e '.[px4]'",
        NO_PYMAVLINK,
    ),
    ("shim --config /nonexistent.toml", "/nonexistent.toml", ""),
    # shard, router, acl
    ("shard --supervisor-id s1 --connect bogus", "bogus", ""),
    ("shard --supervisor-id s1 --connect tcp/127.0.0.1:1 --config /nope.toml", "/nope.toml", ""),
    ("shard --supervisor-id s1 --connect tcp/127.0.0.1:1 --replicas 0", "--replicas", ""),
    ("shard --connect tcp/127.0.0.1:1", "--supervisor-id", ""),
    ("router --lease-ms 5", "--lease-ms", ""),
    ("router --acl /nonexistent.json5", "/nonexistent.json5", ""),
    ("router --listen tls/127.0.0.1:1", "tls/", ""),
    ("router --write-config /nonexistent/r.json5", "/nonexistent", ""),
    ("acl /nonexistent.toml", "/nonexistent.toml", ""),
    ("acl {fleet} -o /nonexistent/a.json5", "/nonexistent", ""),
    ("acl {fleet} --auth bogus", "--auth", ""),
    ("acl {dup_ids}", "drones[2].id", ""),
    # stop, release, stops, estop
    ("stop --reason x --operator-key a={good_key}", "--fleet", ""),
    ("stop --fleet --zone z --reason x --operator-key a={good_key}", "--zone", ""),
    ("stop --fleet --operator-key a={good_key}", "--reason", ""),
    ("stop --fleet --reason x", "--operator-key", ""),
    ("stop --fleet --reason x --operator-key alice", "expected ID=PATH", ""),
    ("stop --fleet --reason x --operator-key a=/nonexistent.key", "/nonexistent.key", ""),
    ("stop --fleet --reason x --operator-key a={open_key}", "mode 644", ""),
    ("stop --fleet --reason x --operator-key b@d={good_key}", "an id is", ""),
    ("stop --drone d/1 --reason x --operator-key a={good_key}", "'d/1'", ""),
    ("stop --zone z --reason x --operator-key a={good_key}", "--config", ""),
    (
        "stop --zone nosuch --policy warehouse-altitude --reason x --operator-key a={good_key}",
        "packing-station",
        "",
    ),
    ("stop --fleet --reason x --operator-key a={good_key} --connect bogus", "bogus", ""),
    ("stop --fleet --reason x --operator-key a={good_key} --wait-s 0", "--wait-s", ""),
    ("release --reason x --operator-key a={good_key}", "--fleet", ""),
    ("release --fleet --reason x --operator-key a={short_key}", "at least 16", ""),
    ("release --fleet --reason x --operator-key a={good_key} --land", "--land", ""),
    ("stops --connect bogus", "bogus", ""),
    ("stops --operator-key a=/nonexistent.key", "/nonexistent.key", ""),
    ("status --connect bogus", "bogus", ""),
    ("status --count 3", "--every", ""),
    ("status --every 0.1", "--every", ""),
    ("status --supervisor-id a/b", "--supervisor-id", ""),
    ("status --zenoh-config /nonexistent.json5", "/nonexistent.json5", ""),
    ("estop --id p --key-file {good_key} --input file:x", "--fleet", ""),
    ("estop --id p --key-file {good_key} --fleet", "--input", ""),
    ("estop --id p --key-file {good_key} --fleet --input gpio:17", "file:PATH or tcp", ""),
    ("estop --id p --key-file {good_key} --fleet --input tcp:localhost:99999", "port 1-65535", ""),
    (
        "estop --id p --key-file {good_key} --fleet --input file:x --timeout-ms 1",
        "--timeout-ms",
        "",
    ),
    ("estop --id p --key-file /nonexistent.key --fleet --trigger", "/nonexistent.key", ""),
    ("estop --id p --key-file {open_key} --fleet --trigger", "mode 644", ""),
    ("estop --id p --key-file {good_key} --zone z --trigger", "--config", ""),
    # bench
    ("bench core --profile nosuch", "cognifly-carbon", ""),
    ("bench core --drones 0", "--drones", ""),
    ("bench core --drones 1,x", "'x'", ""),
    ("bench e2e --rate x", "--rate", ""),
    ("bench e2e --drones 10,x", "'x'", ""),
    ("bench e2e --duration-s -1", "--duration", ""),
    ("bench e2e --pose-rate 0", "--pose-rate", ""),
    ("bench capacity --rate -5", "--rate", ""),
    ("bench scale --rate 0", "--rate", ""),
    ("bench record --drones 0", "--drones", ""),
    ("bench loop --drones 0", "--drones", ""),
    ("bench capacity --low 0", "--low", ""),
    ("bench capacity --low 50 --high 40", "--high 40 must exceed --low 50", ""),
    ("bench capacity --min-answered 2", "--min-answered", ""),
    ("bench capacity --factor 0.5", "--factor", ""),
    ("bench loop --drones 3 --batches 1,4", "--batches [4]: each must be 1..3", ""),
    ("bench audit --log /nonexistent.mcap", "/nonexistent.mcap", ""),
    ("bench trials --trials x", "--trials", ""),
    ("bench scale --shards 0", "--shards", ""),
    ("bench fanout --keys x", "'x'", ""),
    ("bench fanout --modes nosuch", "nosuch", ""),
    ("bench floor --drones x", "'x'", ""),
    ("bench floor --variants minimal+nosuch", "minimal+nosuch", ""),
    ("bench view --seconds x", "--seconds", ""),
    ("bench caps --rounds x", "--rounds", ""),
    ("bench stops --drones 0", "--drones", ""),
    ("bench scenario --drones 0", "--drones", ""),
    ("bench scenario --rate-hz 0", "--rate-hz", ""),
    ("bench nosuch", "nosuch", ""),
    # keys
    ("keys new /proc/nope/k", "/proc/nope/k", ""),
    ("keys new random.mcap", "random.mcap", ""),
    ("keys bogus", "bogus", ""),
]


@pytest.fixture(scope="module")
def workspace(tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    d = tmp_path_factory.mktemp("bad-args")
    (d / "random.mcap").write_bytes(os.urandom(4096))
    (d / "zero.mcap").write_bytes(b"")
    (d / "a-directory").mkdir()
    (d / "empty").mkdir()
    (d / "tmp").mkdir()
    (d / "fleet.toml").write_text('[[drones]]\nid = "d1"\n')
    (d / "rec_typo.toml").write_text('[recording]\ndirectry = "logs"\n')
    (d / "dup_ids.toml").write_text(
        '[[drones]]\nid = "a"\n[[drones]]\nid = "b"\n[[drones]]\nid = "a"\n'
    )
    (d / "bad_endpoint.toml").write_text('[zenoh]\nlisten = ["127.0.0.1:7447"]\n')
    write_key_file(d / "good.key", bytes(range(32)))
    (d / "open.key").write_text(bytes(range(32)).hex() + "\n")
    (d / "open.key").chmod(0o644)
    (d / "short.key").write_text("abcd\n")
    (d / "short.key").chmod(0o600)
    for name, key in (
        ("missing", "/nonexistent.key"),
        ("open", d / "open.key"),
        ("short", d / "short.key"),
    ):
        (d / f"key_{name}.toml").write_text(f'[[drones]]\nid = "d1"\nkey_file = "{key}"\n')
    (d / "op_key_open.toml").write_text(
        f'[stops]\noperators = [{{ id = "a", key_file = "{d / "open.key"}" }}]\n'
    )
    (d / "op_key_drone.toml").write_text(
        f'[[drones]]\nid = "d1"\nkey_file = "{d / "good.key"}"\n'
        f'[stops]\noperators = [{{ id = "a", key_file = "{d / "good.key"}" }}]\n'
    )
    (d / "interlock_unknown.toml").write_text('[stops]\ninterlocks = [{ id = "door" }]\n')
    done = fleetsafe(["profile", "synth", str(d / "campaign"), "--trials", "1"], str(d))
    assert done.returncode == 0, done.stderr
    manifest = (d / "campaign" / "manifest.toml").read_text("utf-8")
    assert 'id = "cognifly-carbon"' in manifest
    (d / "campaign" / "bad.toml").write_text(
        manifest.replace('id = "cognifly-carbon"', 'id = "Bad Id"')
    )
    (d / "bad_toml.toml").write_text("drones = [\n")
    text = CARBON.read_text("utf-8").replace("mass_kg = 0.27", "mass_kg = -0.27")
    assert "mass_kg = -0.27" in text
    (d / "neg_mass.toml").write_text(text)
    names = {
        "random": "random.mcap",
        "zero": "zero.mcap",
        "dir": "a-directory",
        "empty": "empty",
        "tmp": "tmp",
        "fleet": "fleet.toml",
        "rec_typo": "rec_typo.toml",
        "dup_ids": "dup_ids.toml",
        "bad_endpoint": "bad_endpoint.toml",
        "key_missing": "key_missing.toml",
        "key_open": "key_open.toml",
        "key_short": "key_short.toml",
        "open_key": "open.key",
        "good_key": "good.key",
        "op_key_open": "op_key_open.toml",
        "op_key_drone": "op_key_drone.toml",
        "interlock_unknown": "interlock_unknown.toml",
        "short_key": "short.key",
        "bad_manifest": "campaign/bad.toml",
        "bad_toml": "bad_toml.toml",
        "neg_mass": "neg_mass.toml",
    }
    values = {k: str(d / v) for k, v in names.items()}
    values["scenario"] = str(SCENARIO)
    values["cwd"] = str(d)
    return values


def fleetsafe(argv: list[str], cwd: str, prelude: str = "") -> subprocess.CompletedProcess[str]:
    code = f"{prelude}\nimport sys\nfrom supervisor.cli import main\nsys.exit(main(sys.argv[1:]))"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.run(
        [sys.executable, "-c", code, *argv],
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )


@pytest.mark.parametrize(("args", "culprit", "prelude"), ROWS, ids=[r[0] for r in ROWS])
def test_bad_argument_exits_2_with_one_line(
    workspace: dict[str, str], args: str, culprit: str, prelude: str
) -> None:
    argv = [a.format(**workspace) for a in args.split()]
    done = fleetsafe(argv, workspace["cwd"], prelude)
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    shown = f"exit {done.returncode}\nstderr:\n{done.stderr}\nstdout:\n{done.stdout[-2000:]}"
    assert "Traceback" not in done.stderr + done.stdout, shown
    assert done.returncode == 2, shown
    assert len(lines) == 1, shown
    assert lines[0].startswith(f"fleetsafe {argv[0]}"), shown
    assert culprit.format(**workspace) in lines[0], shown
    assert ".rs:" not in lines[0], shown  # never where in zenoh's Rust sources it failed


# Paths given to the commands that certify a log, holding no log: not a usage mistake but no
# evidence (issue 12). The verdict is NO-EVIDENCE with exit 3, the output names every path
# refused and why, and nothing ends in a traceback.
EVIDENCE_ROWS: list[tuple[str, str]] = [
    ("audit /nonexistent.mcap", "nonexistent.mcap"),
    ("audit a-directory", "a-directory"),
    ("audit random.mcap", "random.mcap"),
    ("audit zero.mcap", "zero.mcap"),
    ("fleet-audit empty", "empty"),
    ("fleet-audit /nonexistent", "nonexistent"),
    ("fleet-audit random.mcap", "random.mcap"),
    ("replay /nonexistent.mcap", "nonexistent.mcap"),
    ("replay random.mcap", "random.mcap"),
]


@pytest.mark.parametrize(("args", "culprit"), EVIDENCE_ROWS, ids=[r[0] for r in EVIDENCE_ROWS])
def test_no_log_is_no_evidence_with_exit_3(
    workspace: dict[str, str], args: str, culprit: str
) -> None:
    argv = [a.format(**workspace) for a in args.split()]
    done = fleetsafe(argv, workspace["cwd"], "")
    out = done.stdout + done.stderr
    shown = f"exit {done.returncode}\nstderr:\n{done.stderr}\nstdout:\n{done.stdout[-2000:]}"
    assert "Traceback" not in out, shown
    assert done.returncode == 3, shown
    assert "NO-EVIDENCE" in out and culprit in out, shown


def test_debug_shows_the_traceback(workspace: dict[str, str]) -> None:
    done = fleetsafe(["--debug", "demo", "--airframe", "nosuch"], workspace["cwd"])
    assert done.returncode == 2
    assert "Traceback" in done.stderr and done.stderr.rstrip().splitlines()[-1].startswith(
        "fleetsafe demo: "
    )


def test_every_subcommand_has_rows() -> None:
    first = {r[0].split()[0] for r in ROWS} | {r[0].split()[0] for r in EVIDENCE_ROWS}
    assert set(COMMANDS) <= first, sorted(set(COMMANDS) - first)
    benches = {r[0].split()[1] for r in ROWS if r[0].startswith("bench ")}
    assert set(BENCHMARKS) <= benches, sorted(set(BENCHMARKS) - benches)
    profile = {r[0].split()[1] for r in ROWS if r[0].startswith("profile ")}
    assert {"build", "synth"} <= profile


def test_version_and_description() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "supervisor.cli", "--version"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0 and done.stdout.startswith("fleetsafe 0."), done
    done = subprocess.run(
        [sys.executable, "-m", "supervisor.cli", "--help"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert "safety supervisor for fleets of indoor drones" in done.stdout
    assert "thin dispatcher" not in done.stdout
