"""Bad input on the command line gets one line on stderr, a non-zero exit and no traceback, before
anything starts: every command a hostile but realistic user tried, as a table.

``pytest -s`` prints each row as a table: bad input | what it printed | exit code.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

from retrace.cli.main import main
from retrace.recording.writer import RecordingWriter
from tests.conftest import ROOT, free_port
from tests.planner.test_config_and_route import write_route
from tests.recording.test_files import T0, odom

#: (argv, exit status, a piece of the one line it must print). ``{d}`` is the test's folder.
BAD_INPUT: list[tuple[str, int, str]] = [
    ("route info {d}/route --png {d}/absent/x.png", 2, "argument --png: {d}/absent/x.png: folder {d}/absent does"),
    ("repeat {d}/route --config {d}/binary.toml", 1, "is not TOML"),
    ("up {d}", 1, "is a folder, not a launch file"),
    ("up {d}/binary.toml", 1, "not valid TOML"),
    ("demo --route {d}/missing.toml", 2, "argument --route: {d}/missing.toml: cannot read the route plan"),
    ("demo --route {d}/bad.toml", 2, "argument --route: {d}/bad.toml: not a TOML route plan"),
    ("demo --route {d}/nan.toml", 2, "argument --route: {d}/nan.toml: not a route plan"),
    ("demo --rate -1", 2, "argument --rate: '-1' must not be negative"),
    ("demo --rate nan", 2, "argument --rate: 'nan' is not a finite number"),
    ("demo --camera-rate-hz 0", 2, "argument --camera-rate-hz: '0' must be greater than 0"),
    ("demo --camera-latency-ms 5000", 2, "argument --camera-latency-ms: '5000' is not in [0, 1000] ms"),
    ("demo --speed -1", 2, "argument --speed: '-1' is not in (0, 2] m/s"),
    ("demo --speed 0", 2, "argument --speed: '0' is not in (0, 2] m/s"),
    ("demo --speed 100", 2, "argument --speed: '100' is not in (0, 2] m/s"),
    ("demo --speed nan", 2, "argument --speed: 'nan' is not a finite number"),
    ("demo --run-dir {d}", 2, "argument --run-dir: {d} already holds files"),
    ("demo --run-dir {d}/absent/run", 2, "argument --run-dir: {d}/absent/run: folder {d}/absent does"),
    ("eval --speed 3", 2, "argument --speed: '3' is not in (0, 2] m/s"),
    ("secure init /proc/nope --robot-address 192.168.131.1", 1, "cannot create /proc/nope"),
    ("secure init {d}/certs --robot-address 192.168.131.1 --port 70000", 2, "argument --port: '70000' is not a port"),
    ("status --robot Bad!", 2, "argument --robot: 'Bad!' is not a valid key chunk"),
    ("pong --name 'Two Words'", 2, "argument --name: 'Two Words' is not a valid key chunk"),
    ("pong --zenoh-config {d}/absent/zenoh.json5", 1, "Zenoh config file {d}/absent/zenoh.json5 does not exist"),
    ("record --chunk-mb -1", 2, "argument --chunk-mb: '-1' must be greater than 0"),
    ("record --queue-mb -5", 2, "argument --queue-mb: '-5' must be greater than 0"),
    ("record --flush-interval 0", 2, "argument --flush-interval: '0' must be greater than 0"),
    ("record -o {d}/absent/x.mcap", 2, "argument -o/--output: {d}/absent/x.mcap: folder {d}/absent does"),
    ("record 'odom//x'", 2, "argument KEY: 'odom//x' is not a key expression"),
    ("echo /odom", 2, "argument key: '/odom' is not a key expression"),
    ("replay {d}/run.mcap --rate -1", 2, "argument --rate: '-1' must not be negative"),
    ("replay {d}/run.mcap --rate nan", 2, "argument --rate: 'nan' is not a finite number"),
    ("replay {d}/run.mcap --start 1e9", 2, "--start 1e+09 s is past the end of {d}/run.mcap (4.0 s long)"),
    ("replay {d}/run.mcap --start 2 --end 1", 2, "argument --end: 1 is not after --start 2"),
    ("replay-control rate nan", 2, "argument value: 'nan' is not a finite number"),
    ("teach-drive --route {d}/bad.toml", 2, "argument --route: {d}/bad.toml: not a TOML route plan"),
    ("sim --odom-scale nan", 2, "argument --odom-scale: 'nan' is not a finite number"),
    ("camera --source sim --jpeg-quality 500", 2, "argument --jpeg-quality: '500' is not in [1, 100]"),
    ("mcu-emulator --feedback-rate-hz 0", 2, "argument --feedback-rate-hz: '0' must be greater than 0"),
    ("ping -n 0", 2, "argument -n/--count: '0' must be greater than 0"),
    ("teleop --max-speed 5", 2, "argument --max-speed: '5' is not in (0, 2] m/s"),
    ("jackal-driver --port /dev/null --max-speed-mps nan", 2, "argument --max-speed-mps: 'nan' is not a finite"),
    ("jackal-driver --port /dev/null --max-speed-mps 5", 2, "argument --max-speed-mps: '5' is not in (0, 2] m/s"),
    ("jackal-driver --port /dev/null --watchdog-s 0", 2, "argument --watchdog-s: '0' must be greater than 0"),
]


@pytest.fixture(scope="module")
def folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A route, a binary file, a broken and a NaN route plan, a 4 s recording."""
    d = tmp_path_factory.mktemp("bad-input")
    write_route(d / "route")
    (d / "binary.toml").write_bytes(bytes(range(256)) * 4)
    (d / "bad.toml").write_text("this = [is not toml\n")
    (d / "nan.toml").write_text('start = [0, 0, 0]\n[[segment]]\nkind = "straight"\nlength_m = nan\n')
    writer = RecordingWriter(d / "run.mcap", fsync=False)
    for i in range(201):
        writer.add("retrace/r1/odom", odom(i + 1, T0 + i * 20_000_000), T0 + i * 20_000_000)
    writer.close()
    return d


def _env() -> dict[str, str]:
    return {**os.environ, "RETRACE_RENDEZVOUS": f"tcp/127.0.0.1:{free_port()}", "RETRACE_ROBOT": "badinput",
            "PYTHONUNBUFFERED": "1"}


@pytest.mark.timeout(60)  # a row that is accepted by mistake would start running here
@pytest.mark.parametrize(("argv", "code", "piece"), BAD_INPUT, ids=[row[0].split(" --")[0][:40] + " " + row[0][-24:]
                                                                   for row in BAD_INPUT])
def test_bad_input_is_one_line_and_a_non_zero_exit(argv: str, code: int, piece: str, folder: Path, capsys,
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    """Through ``retrace``'s own entry point, in this process (each row fails before anything
    starts: no session, no child, no signal handler). ``pytest -s`` prints the row."""
    for key, value in _env().items():
        monkeypatch.setenv(key, value)
    try:
        status = main(shlex.split(argv.format(d=folder)))
    except SystemExit as exc:  # argparse's exit, or SystemExit("one line")
        if isinstance(exc.code, str):
            print(exc.code, file=sys.stderr)
        status = 1 if isinstance(exc.code, str) else exc.code
    out, err = capsys.readouterr()
    print(f"| `retrace {argv.format(d='D')}` | `{err.strip().replace(str(folder), 'D')}` | {status} |")
    assert out == "" and status == code and err.count("\n") == 1 and piece.format(d=folder) in err, (status, err)
    assert not (folder / "certs").exists() and not (folder / "absent").exists()  # nothing made


def test_the_entry_point_prints_one_line(folder: Path) -> None:
    """The same through a real ``python -m retrace`` process."""
    result = subprocess.run([sys.executable, "-m", "retrace", "demo", "--speed", "nan"], env=_env(), cwd=ROOT,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and result.stdout == ""
    assert result.stderr == "retrace demo: error: argument --speed: 'nan' is not a finite number " \
                            "(see retrace demo --help)\n"


def test_a_closed_stdout_is_a_quiet_exit(folder: Path) -> None:
    """`retrace control list | head`: the reader goes away; no BrokenPipeError traceback."""
    proc = subprocess.Popen([sys.executable, "-m", "retrace", "control", "--timeout-s", "0.2", "list"], env=_env(),
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.stdout.close()  # the pipe's reader is gone before the first line is written
    err = proc.stderr.read()
    assert proc.wait(60) == 141 and err == "", err  # as if killed by SIGPIPE, quietly


@pytest.mark.slow
def test_a_demo_whose_child_fails_says_why_in_one_line(tmp_path: Path) -> None:
    """Every child of the demo fails at once (a Zenoh config file that is not there): the demo
    stops the rest and ends with one line naming the child, why, and its log; no traceback."""
    missing = tmp_path / "absent" / "zenoh.json5"
    env = {**_env(), "RETRACE_ZENOH_CONFIG": str(missing)}
    result = subprocess.run([sys.executable, "-m", "retrace", "demo", "--route", "short", "--run-dir",
                             str(tmp_path / "run")], env=env, cwd=ROOT, capture_output=True, text=True, timeout=120)
    last = result.stderr.splitlines()[-1]
    assert result.returncode == 1 and "Traceback" not in result.stderr, result.stderr
    assert last.startswith("retrace demo: teach") and " exited early: " in last, last
    assert f"Zenoh config file {missing} does not exist" in last
    assert f"(log: {tmp_path / 'run' / 'logs'}" in last
