"""Smoke tests of the ``ttdp`` command on the tiny preset: train, resume, evaluate, simulate,
experiments-free paths, and clean errors for bad arguments and broken run directories."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from ttdp.cli import main


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("cli") / "run"
    rc = main(["train", "pusher", "--preset", "tiny", "--out", str(out), "--iterations", "2",
               "--eval-every", "0", "--quiet"])
    assert rc == 0
    return out


def test_train_writes_run_files(run_dir: Path) -> None:
    for name in ("run.json", "checkpoint.pt", "solution.pt", "history.json"):
        assert (run_dir / name).is_file(), name
    hist = json.loads((run_dir / "history.json").read_text())
    assert [r["iteration"] for r in hist["iterations"]] == [1, 2]
    run = json.loads((run_dir / "run.json").read_text())
    assert run["preset"] == "tiny" and run["solver_overrides"]["max_iterations"] == 2


def test_resume_continues_and_matches_uninterrupted(run_dir: Path, tmp_path: Path) -> None:
    """Resuming a 2-iteration run to 3 iterations gives the same V as a straight 3-iteration run."""
    from ttdp.dp import Solution
    from ttdp.tt import norm

    rc = main(["train", "pusher", "--preset", "tiny", "--out", str(run_dir), "--resume",
               "--iterations", "3", "--eval-every", "0", "--quiet"])
    assert rc == 0
    hist = json.loads((run_dir / "history.json").read_text())
    assert [r["iteration"] for r in hist["iterations"]] == [1, 2, 3]
    straight = tmp_path / "straight"
    assert main(["train", "pusher", "--preset", "tiny", "--out", str(straight), "--iterations",
                 "3", "--eval-every", "0", "--quiet"]) == 0
    a = Solution.load(run_dir / "solution.pt")
    b = Solution.load(straight / "solution.pt")
    assert a.iterations == b.iterations == 3
    assert float(norm(a.V - b.V)) <= 1e-10 * max(1.0, float(norm(b.V)))


def test_evaluate_json(run_dir: Path, capsys) -> None:
    rc = main(["evaluate", str(run_dir), "--episodes", "4", "--set", "central", "--seed", "3",
               "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert d["n"] == 4 and 0.0 <= d["success_rate"] <= 1.0
    assert {"strict_success_rate", "position_error_median", "theta_error_p95",
            "episodes_left_domain"} <= set(d)


def test_simulate_gif_and_png(run_dir: Path, tmp_path: Path, capsys) -> None:
    gif, png = tmp_path / "ep.gif", tmp_path / "ep.png"
    rc = main(["simulate", str(run_dir), "--init", "0.1", "0.1", "0.3", "--seconds", "2",
               "--gif", str(gif), "--png", str(png), "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert gif.stat().st_size > 1000 and png.stat().st_size > 1000
    assert gif.read_bytes()[:3] == b"GIF" and png.read_bytes()[:4] == b"\x89PNG"
    assert {"x_err", "y_err", "theta_err", "switches"} <= set(d)


def test_missing_run_dir_is_a_clean_error(tmp_path: Path, capsys) -> None:
    rc = main(["evaluate", str(tmp_path / "nope")])
    assert rc == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("ttdp: error:") and "does not exist" in err and "\n" not in err


def test_corrupt_solution_is_a_clean_error(run_dir: Path, tmp_path: Path, capsys) -> None:
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "run.json").write_text((run_dir / "run.json").read_text())
    (bad / "solution.pt").write_bytes((run_dir / "solution.pt").read_bytes()[:200])
    rc = main(["evaluate", str(bad), "--episodes", "2"])
    assert rc == 1
    assert "corrupt" in capsys.readouterr().err


def test_corrupt_run_json_is_a_clean_error(tmp_path: Path, capsys) -> None:
    (tmp_path / "run.json").write_text("{not json")
    assert main(["evaluate", str(tmp_path)]) == 1
    assert "corrupt run file" in capsys.readouterr().err


def test_refuses_to_overwrite_a_run(run_dir: Path, capsys) -> None:
    rc = main(["train", "pusher", "--preset", "tiny", "--out", str(run_dir), "--quiet"])
    assert rc == 1
    assert "already holds a run" in capsys.readouterr().err


def test_resume_with_other_preset_is_refused(run_dir: Path, capsys) -> None:
    rc = main(["train", "pusher", "--preset", "quick", "--out", str(run_dir), "--resume",
               "--quiet"])
    assert rc == 1
    assert "preset 'tiny'" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        ["train", "pusher", "--preset", "huge", "--out", "x"],
        ["train", "cartwheel", "--out", "x"],
        ["train", "pusher"],
        ["evaluate", "x", "--episodes", "0"],
        ["evaluate", "x", "--set", "middle"],
        ["simulate", "x", "--init", "0.1", "nan", "0.2"],  # --init takes any task's state
    ],
)
def test_bad_arguments_exit_2(argv: list[str]) -> None:
    # argparse exits (SystemExit); names known only once the task is looked up return 2
    try:
        code = main(argv)
    except SystemExit as e:
        code = e.code
    assert code == 2


def test_help_does_not_import_torch() -> None:
    code = "import sys; from ttdp.cli import main; import contextlib, io\n" \
           "with contextlib.redirect_stdout(io.StringIO()):\n" \
           "    try: main(['--help'])\n" \
           "    except SystemExit: pass\n" \
           "print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_bench_json(run_dir: Path, capsys) -> None:
    assert main(["bench", str(run_dir), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["preset"] == "tiny" and d["policy_latency_1_state_ms"] > 0
    assert d["rank_A_max"] >= 1 and d["iterations"] >= 2


def test_experiments_report(run_dir: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "exp"
    assert main(["experiments", str(run_dir), "--out", str(out), "--episodes", "2"]) == 0
    report = (out / "report.md").read_text()
    assert "Table I" in report and "with disturbance" in report and "changed face" in report
    res = json.loads((out / "results.json").read_text())
    assert res["success"]["full"]["n"] == 2 and len(res["fig2"]) == 4
    for name in ("fig2_trajectories.png", "table1_reaching.png", "table1_with_weight.png",
                 "table1_with_disturbance.png", "success_map_central.png",
                 "success_map_full.png"):
        assert (out / name).stat().st_size > 1000
    # the feedback baseline side by side, on the same starts
    assert "Against the feedback baseline" in report
    assert "![full set](success_map_full.png)" in report
    cmp = res["comparison"]
    assert set(cmp) == {"central", "full"}
    for which in ("central", "full"):
        assert set(cmp[which]) == {"TT policy", "feedback baseline"}
        assert cmp[which]["TT policy"] == res["success"][which]
        bl = cmp[which]["feedback baseline"]
        assert bl["n"] == 2 and bl["success_rate"] == 1.0 and bl["return_dp_mean"] < 0
        assert f"| {which} | feedback baseline | 100.0% |" in report
