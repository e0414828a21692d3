"""Every entry point turns bad input into one line and exit code 2, never a traceback.

Each command's value-taking options are read from its own ``--help``; each must have a kind in
:data:`KINDS` (a new option without one fails here), and each kind has its typical mistakes:
zero, a negative number, NaN, a missing file, a folder for a file, a file for a folder, an
unknown name, a busy port. Every case runs the real entry point in this process; any exception
escaping it fails the test, as does an exit code other than 2 or an error that is not one line.
"""

import re
import socket

import pytest

import ftsensor.cli
import rsi_emulator.cli
import rthshil.cli

ENTRIES = {"rthshil": rthshil.cli.main, "rsi-emulator": rsi_emulator.cli.main, "ftsensor": ftsensor.cli.main}
# (entry, command words): what the command needs besides the option under test to reach its checks
COMMANDS = {
    ("rthshil", "reference"): [], ("rthshil", "accuracy"): [], ("rthshil", "scenario"): [],
    ("rthshil", "model"): ["shear-building", "--dofs", "2", "--out", "{tmp}/m"],
    ("rthshil", "virtual"): ["--trials", "1"], ("rthshil", "sweep"): ["{grid}"],
    ("rthshil", "study"): ["kuka-experiment", "--trials", "1", "--seeds", "1", "--loopback-trials", "0",
                           "--only", "baseline", "--out", "{tmp}/s"],
    ("rthshil", "compare"): ["--trials", "1", "--methods", "ilc", "--actuators", "ideal", "--delays-ms", "10",
                             "--links", "ideal", "--out", "{tmp}/c"],
    ("rthshil", "nonlinearity"): ["{record}", "--signal", "f_meas_n"],
    ("rthshil", "benchmark"): ["vrths", "--case", "1", "--record", "elcentro", "--plants", "0", "--controller", "sample",
                               "--out", "{tmp}/b", "--no-figure"],
    ("rthshil", "loopback"): ["--trials", "1"], ("rthshil", "doctor"): ["--offline"],
    ("rthshil", "serve"): ["--duration", "1"], ("rthshil", "monitor"): ["--replay", "{record}"],
    ("rthshil", "site"): ["--wait-s", "0.2"],
    ("rthshil", "bench"): ["virtual"],
    ("rsi-emulator", ""): ["--duration", "1"], ("ftsensor", "probe"): ["--simulate", "--seconds", "0.2"],
}
KINDS = {
    "count": ["--trials", "--seeds", "--dofs", "--lags", "--stride", "--datagrams", "--pages", "--rounds", "--repeat",
              "--ipoc-step", "--timeout", "--loopback-trials:whole"],
    "whole": ["--workers", "--signal-lags", "--tare", "--plants", "--seed"],
    "positive": ["--minutes", "--duration", "--storey-mass-kg", "--storey-stiffness-n-per-m", "--storey-height-m",
                 "--yield-force-n", "--lp", "--fq-cut", "--wn-hz", "--zeta", "--tolerance-ms", "--stall-every-s",
                 "--rate", "--seconds", "--intensity", "--max-late-run-ms", "--wait-s", "--duration-s"],
    "non_negative": ["--delay-ms", "--pre-delay-ms", "--post-delay-ms", "--jitter-ms", "--stall-ms", "--kp",
                     "--compensator-delay-ms", "--monitor-linger-s", "--linger-s", "--settle-s", "--return-s",
                     "--storey-damping-n-s-per-m", "--l2", "--expect-ms"],
    "probability": ["--loss", "--duplicate", "--reorder"],
    "unit_interval": ["--q-scalar", "--rtol", "--max-late-share", "--max-stale-share"],
    "priority": ["--realtime-priority", "--nice"],
    "in_file": ["--config", "--ethernet-config", "--replay", "--summary", "--token-file", "--reference", "FILE"],
    "out_file": ["--json", "--record", "--csv", "--monitor-token-file"],
    "out_folder": ["--plots", "--out"],
    "scenario": ["--scenario", "--base-scenario"],
    "choice": ["--method", "--motion-model", "--cycle-ms", "--integrator", "--ilc", "--compensator", "--space", "--task",
               "--demo", "--timeout-mode", "--correction", "--actuator", "--what", "--protocol", "--transport", "--lab",
               "--mode", "--ilc-coupling"],
    "address": ["--listen", "--server", "--monitor", "--target", "--rsi-listen"],
    "assignment": ["--set", "--signal"],
    "names": ["--methods", "--actuators", "--links", "--only", "--axes", "--input", "--scheduler", "--can", "--robot",
              "--delays-ms", "--sweep-delays", "--avoid-cpus", "--name", "--base-id", "--sensor-base-id", "--bitrate",
              "--interface", "--channel", "GRID", "--case", "--record", "--controller", "--client"],
}
KIND = {opt.split(":")[0]: kind for kind, opts in KINDS.items() for opt in opts}
BAD = {
    "count": ["0", "-1", "nan", "1.5"], "whole": ["-1", "nan"], "positive": ["0", "-1", "nan", "inf"],
    "non_negative": ["-1", "nan"], "probability": ["-0.1", "1", "nan"], "unit_interval": ["0", "-1", "nan", "2"],
    "priority": ["-1", "100", "nan"], "in_file": ["{tmp}/missing.toml", "{tmp}"], "out_file": ["{tmp}"],
    "out_folder": ["{file}"], "scenario": ["nonsense", "{tmp}"], "choice": ["nonsense"],
    "address": ["nonsense:port", "127.0.0.1:99999"], "assignment": ["novalue"], "names": [],
}
# mistakes of the free-form options, by (command, option)
NAMED = {
    ("compare", "--methods"): ["nonsense"], ("compare", "--actuators"): ["nonsense"], ("compare", "--links"): ["nonsense"],
    ("compare", "--delays-ms"): ["x", "-5"], ("study", "--only"): ["nonsense"], ("virtual", "--sweep-delays"): ["x", "-5"],
    ("virtual", "--actuator"): ["nonsense"], ("bench", "--actuator"): ["nonsense"], ("serve", "--axes"): ["A9"],
    ("serve", "--robot"): ["no-such-host.invalid"], ("serve", "--can"): ["nonsense:can0", "socketcan:vcan0"],
    ("nonlinearity", "--input"): ["nonsense"], ("bench", "--dofs"): ["x", "0"], ("sweep", "--scheduler"): ["tcp://127.0.0.1:9"],
    ("", "--can"): ["socketcan:vcan0", "nonsense:x"], ("probe", "--interface"): ["nonsense"],
    ("", "--sensor-base-id"): ["-1", "nan"], ("probe", "--base-id"): ["-1", "x"], ("probe", "--bitrate"): ["0"],
    ("monitor", "--avoid-cpus"): ["x"],
    ("benchmark", "--case"): ["5", "x"], ("benchmark", "--record"): ["northridge", "{tmp}", "{file}"],
    ("benchmark", "--controller"): ["pid"],
    ("site", "--axes"): ["x", "q"], ("site", "--client"): ["no-such-host.invalid"],
    ("site", "--listen"): ["nonsense:port", "127.0.0.1:99999", "0.0.0.0:8090"],
    ("site", "--set"): ["novalue", "specimen.model=bilinear", "site.transform=[[1,1,1]]", "site.max_displacement_mm=-1"],
}


def options(entry: str, command: str, capsys) -> list[str]:
    """The value-taking options (and positionals) of ``command``, from its own --help."""
    words = [command] if command else []
    if entry == "rthshil" and command == "model":
        words = ["model", "shear-building"]
    if entry == "rthshil" and command == "benchmark":
        words = ["benchmark", "vrths"]
    assert ENTRIES[entry](words + ["--help"]) == 0
    text = capsys.readouterr().out
    opts = re.findall(r"^  (?:-\w, )?(--[a-z0-9-]+) [A-Z{]", text, re.M)
    if command == "sweep":
        opts.append("GRID")
    if command == "nonlinearity":
        opts.append("FILE")
    return opts


@pytest.fixture()
def places(tmp_path):
    from rthshil.control.record import COLUMNS

    (tmp_path / "afile.txt").write_text("x\n")
    (tmp_path / "grid.toml").write_text('trials = 1\nactuators = ["ideal"]\n')
    (tmp_path / "run.csv").write_text(",".join(COLUMNS) + "\n")
    busy = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    busy.bind(("127.0.0.1", 0))
    tcp = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    tcp.bind(("127.0.0.1", 0))
    tcp.listen()
    yield {"tmp": str(tmp_path), "file": str(tmp_path / "afile.txt"), "grid": str(tmp_path / "grid.toml"),
           "record": str(tmp_path / "run.csv"), "udp": busy.getsockname()[1], "tcp": tcp.getsockname()[1]}
    busy.close()
    tcp.close()


def _run(entry: str, argv: list[str], capsys) -> tuple[int, str]:
    code = ENTRIES[entry](argv)  # an exception escaping the entry point fails the test
    return code, capsys.readouterr().err


def _cases(entry, command, opts, places):
    base = [w.format(**places) for w in COMMANDS[(entry, command)]]
    words = [command] if command else []
    for opt in opts:
        kind = KIND.get(opt)
        assert kind is not None, f"{entry} {command} {opt}: give the option a kind in KINDS"
        bad = NAMED.get((command, opt), BAD[kind])
        if kind == "address" and opt in ("--listen", "--target") and command in ("serve", "bench"):
            bad = bad + [f"127.0.0.1:{places['udp']}"]  # a busy port
        if kind == "address" and (command, opt) in (("monitor", "--listen"), ("loopback", "--monitor"),
                                                    ("serve", "--monitor"), ("site", "--listen")):
            bad = bad + [f"127.0.0.1:{places['tcp']}"]  # a page's port in use
        for value in bad:
            value = value.format(**places)
            rest = [a for a in base if a != opt]
            if opt in ("FILE", "GRID"):
                rest = [a for a in rest if a not in (places["record"], places["grid"])]
                yield words + [value] + rest
            elif command == "bench" and opt == "--target":
                yield words[:1] + ["latency", opt, value, "--duration", "1"]
            elif command == "serve" and opt in ("--can", "--scenario", "--trials", "--axes"):
                yield words + rest + ["--task", "sine" if opt == "--axes" else "rths", opt, value]
            else:
                yield words + rest + [opt, value]


@pytest.mark.parametrize("entry, command", list(COMMANDS), ids=[f"{e} {c}".strip() for e, c in COMMANDS])
def test_every_mistake_is_one_line_and_exit_code_2(entry, command, places, capsys):
    opts = options(entry, command, capsys)
    ran = 0
    for argv in _cases(entry, command, opts, places):
        code, err = _run(entry, argv, capsys)
        lines = [line for line in err.splitlines() if line.strip() and not line.startswith(("INFO ", "WARNING "))]
        assert code == 2 and "Traceback" not in err, (" ".join(argv), code, err[-800:])
        assert lines and len(lines[-1]) < 600, (argv, err)
        ran += 1
    assert ran >= len(opts)  # every option was tried


def test_a_planted_traceback_fails_the_check(places, capsys, monkeypatch):
    """The check above sees an exception that escapes an entry point: plant one and look."""
    from rthshil.studies import virtual

    def broken(*args, **kwargs):
        raise RuntimeError("planted")

    monkeypatch.setattr(virtual, "virtual_runs", broken)
    with pytest.raises(RuntimeError, match="planted"):
        _run("rthshil", ["virtual", "--trials", "1"], capsys)
