"""The CLI exit-code contract for every subcommand (issue 15, items 4-6): 0 success, 1 missing or
corrupt files, 2 bad arguments naming the argument; every error one line ``ttdp: error: ...``,
never a traceback; plus a property-based fuzz over argument lists."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from ttdp.cli import MAX_SECONDS, main
from ttdp.systems.pusher_slider.rollout import MAX_EPISODE_SECONDS


def _run(argv: list[str], capsys) -> tuple[int, str, str]:
    capsys.readouterr()
    threads = torch.get_num_threads()
    try:
        code = main(argv)
    except SystemExit as e:  # argparse
        code = e.code
    finally:
        torch.set_num_threads(threads)
    out, err = capsys.readouterr()
    return code, out, err


def _check_error(code: int, err: str, expected: int) -> None:
    assert code == expected, err
    lines = err.splitlines()
    errors = [ln for ln in lines if not ln.startswith("ttdp: warning:")]
    assert len(errors) == 1 and errors[0].startswith("ttdp: error: "), err
    assert "Traceback" not in err
    if expected == 2:
        assert "argument" in errors[0], err


@pytest.fixture(scope="module")
def broken(tmp_path_factory, tiny_run) -> dict[str, Path]:
    """Run directories with one damaged file each."""
    base = tmp_path_factory.mktemp("broken")
    out = {}
    for name, fname, content in (
        ("run_list", "run.json", b"[]"),
        ("run_null", "run.json", b"null"),
        ("run_junk", "run.json", b"{oops"),
        ("solution_junk", "solution.pt", b"PK\x03\x04junk"),
        ("history_keys", "history.json", b'{"iterations": [{"iteration": 1}]}'),
    ):
        d = base / name
        d.mkdir()
        for f in ("run.json", "solution.pt", "checkpoint.pt", "history.json"):
            (d / f).write_bytes((tiny_run / f).read_bytes())
        (d / fname).write_bytes(content)
        out[name] = d
    out["empty"] = base / "empty"
    out["empty"].mkdir()
    out["missing"] = base / "missing"
    return out


def test_max_seconds_matches_the_library():
    assert MAX_SECONDS == MAX_EPISODE_SECONDS


BAD_ARGS = [
    ["train", "pusher", "--preset", "huge", "--out", "x"],
    ["train", "cartwheel", "--out", "x"],
    ["train", "pusher"],
    ["train", "pusher", "--out", ""],
    ["train", "pusher", "--out", "   "],
    ["train", "pusher", "--out", "x", "--iterations", "0"],
    ["train", "pusher", "--out", "x", "--eval-every", "-1"],
    ["train", "pusher", "--out", "x", "--eval-episodes", "100000000"],
    ["train", "pusher", "--out", "x", "--dtype", "float16"],
    ["train", "pusher", "--out", "x", "--device", "meta"],
    ["train", "pusher", "--out", "x", "--device", "nonsense"],
    ["--threads", "32768", "train", "pusher", "--out", "x"],
    ["--threads", "0", "evaluate", "x"],
    ["--threads", "two", "evaluate", "x"],
    ["evaluate", "x", "--episodes", "0"],
    ["evaluate", "x", "--episodes", "1000000000"],
    ["evaluate", "x", "--set", "middle"],
    ["evaluate", "x", "--seed", "-1"],
    ["evaluate", "x", "--seed", str(2**64)],
    ["evaluate", ""],
    ["simulate", "x", "--init", "0.1", "nan", "0.2"],  # --init takes any task's state
    ["simulate", "x", "--init", "0.1", "nan", "0"],
    ["simulate", "x", "--init", "0.1", "0.1", "inf"],
    *[["simulate", "x", "--init", "0.1", "0.1", "0", "--seconds", v]
      for v in ("inf", "-inf", "nan", "1e12", "0", "-1", "3601", "ten")],
    ["simulate", "x", "--init", "0.1", "0.1", "0", "--gif", "out.png"],
    ["simulate", "x", "--init", "0.1", "0.1", "0", "--gif", ".gif"],
    ["simulate", "x", "--init", "0.1", "0.1", "0", "--png", "out.gif"],
    ["experiments", "x", "--out", ""],
    ["experiments", "x"],
    ["experiments", "x", "--out", "y", "--episodes", "-3"],
    ["bench", ""],
    ["frobnicate"],
    ["evaluate", "x", "--no-such-option"],
    [],
]


@pytest.mark.parametrize("argv", BAD_ARGS, ids=lambda a: " ".join(a) or "<none>")
def test_bad_arguments_exit_2_in_one_line(argv, capsys):
    code, _, err = _run(argv, capsys)
    if not argv:  # no command: the help, exit 2
        assert code == 2
        return
    _check_error(code, err, 2)


def test_init_outside_the_domain_exits_2(tiny_run, capsys):
    code, _, err = _run(["simulate", str(tiny_run), "--init", "5", "0", "0"], capsys)
    _check_error(code, err, 2)
    assert "--init" in err


CASES = ["run_list", "run_null", "run_junk", "solution_junk", "empty", "missing"]


@pytest.mark.parametrize(
    "cmd, case",
    [(c, k) for c in ("evaluate", "simulate", "experiments", "bench", "resume") for k in CASES
     # resume reads the checkpoint (intact there), not the solution
     if not (c == "resume" and k == "solution_junk")],
)
def test_missing_or_corrupt_files_exit_1(broken, cmd, case, tmp_path, capsys):
    d = str(broken[case])
    argv = {
        "evaluate": ["evaluate", d, "--episodes", "1"],
        "simulate": ["simulate", d, "--init", "0.1", "0.1", "0", "--seconds", "1"],
        "experiments": ["experiments", d, "--out", str(tmp_path / "x"), "--episodes", "1"],
        "bench": ["bench", d],
        "resume": ["train", "pusher", "--preset", "tiny", "--out", d, "--resume", "--quiet"],
    }[cmd]
    code, _, err = _run(argv, capsys)
    _check_error(code, err, 1)


def test_history_missing_keys_exit_1_for_bench(broken, capsys):
    code, _, err = _run(["bench", str(broken["history_keys"])], capsys)
    _check_error(code, err, 1)
    assert "corrupt history" in err


def test_train_into_existing_run_exit_1(tiny_run, capsys):
    code, _, err = _run(["train", "pusher", "--preset", "tiny", "--out", str(tiny_run),
                         "--quiet"], capsys)
    _check_error(code, err, 1)


def test_unwritable_output_exits_1(tiny_run, tmp_path, capsys):
    (tmp_path / "file").write_text("")
    gif = tmp_path / "file" / "a.gif"  # under a regular file: cannot be created
    code, _, err = _run(["simulate", str(tiny_run), "--init", "0.1", "0.1", "0", "--seconds",
                         "0.1", "--gif", str(gif)], capsys)
    _check_error(code, err, 1)


def test_successes_exit_0(tiny_run, broken, capsys):
    # the largest seed parses (and fails later only because the run is missing)
    code, _, err = _run(["evaluate", str(broken["missing"]), "--seed", str(2**63 - 1)], capsys)
    _check_error(code, err, 1)
    code, out, _ = _run(["simulate", str(tiny_run), "--init", "0.1", "0.1", "0", "--seconds",
                         "0.5", "--json"], capsys)
    assert code == 0 and "x_err" in json.loads(out)
    code, _, _ = _run(["--version"], capsys)
    assert code == 0


def test_threads_at_the_cpu_count_is_accepted(broken, capsys):
    n = os.cpu_count() or 1
    code, _, err = _run(["--threads", str(n), "bench", str(broken["missing"])], capsys)
    _check_error(code, err, 1)  # parsed; fails on the missing run
    code, _, err = _run(["--threads", str(n + 1), "bench", str(broken["missing"])], capsys)
    _check_error(code, err, 2)


def test_no_traceback_in_a_real_process(broken):
    """The installed entry point, end to end: one line on stderr, exit 1 and 2."""
    cases = [(["evaluate", str(broken["run_list"])], 1),
             (["--threads", "32768", "evaluate", str(broken["run_list"])], 2)]
    for argv, expected in cases:
        p = subprocess.run([sys.executable, "-m", "ttdp.cli", *argv], capture_output=True,
                           text=True, timeout=120)
        assert p.returncode == expected, p.stderr
        assert p.stderr.count("\n") == 1 and p.stderr.startswith("ttdp: error:"), p.stderr


# ----- property-based fuzz ------------------------------------------------------------------
OPTIONS = ["--preset", "--out", "--resume", "--device", "--dtype", "--iterations", "--eval-every",
           "--eval-episodes", "--quiet", "--episodes", "--set", "--seed", "--json", "--init",
           "--weight", "--disturb", "--seconds", "--gif", "--png", "--threads", "--version",
           "--help-me", "-x", "--"]
VALUES = ["", " ", "0", "-1", "1", "2", "1e12", "inf", "-inf", "nan", "32768", str(2**64),
          "tiny", "quick", "paper", "huge", "float32", "float64", "float16", "cpu", "meta",
          "cuda:7", "central", "full", "a.gif", "a.png", "a.txt", "0.1", "-0.3", "\u00e9",
          "pusher", "x" * 300]
token = st.one_of(st.sampled_from(OPTIONS), st.sampled_from(VALUES),
                  st.text(alphabet=st.characters(blacklist_categories=("Cs",)), max_size=6))


@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture,
                                 HealthCheck.too_slow])
@given(cmd=st.sampled_from(["train", "evaluate", "simulate", "experiments", "bench"]),
       rest=st.lists(token, max_size=7))
def test_fuzzed_arguments_never_trace_back(broken, tiny_run, cmd, rest, capsys):
    # The run argument points where any valid command fails fast: a missing run, or (train) a
    # directory that already holds a run (no --force among the tokens).
    rest = [t for t in rest if t not in ("--force", "--help", "-h")]
    if cmd == "train":
        argv = ["train", "pusher", "--out", str(tiny_run), *rest]
    else:
        argv = [cmd, str(broken["missing"]), *rest]
    if "--out" in rest and cmd == "train":
        return  # a fuzzed --out could name a fresh directory and start a real training
    if "--resume" in rest and cmd == "train":
        argv = [a for a in argv if a != "--resume"]
    code, _, err = _run(argv, capsys)
    if code == 0:
        return  # e.g. --version
    assert code in (1, 2), (argv, code, err)
    _check_error(code, err, code)
