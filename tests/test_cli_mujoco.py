"""``ttdp evaluate/simulate --sim mujoco`` on a tiny run (skipped without the mujoco extra)."""

import json
from pathlib import Path

import pytest

pytest.importorskip("mujoco")

from ttdp.cli import main  # noqa: E402


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("cli_mj") / "run"
    rc = main(["train", "pusher", "--preset", "tiny", "--out", str(out), "--iterations", "1",
               "--eval-every", "0", "--quiet"])
    assert rc == 0
    return out


def test_evaluate_in_mujoco_json(run_dir: Path, capsys) -> None:
    rc = main(["evaluate", str(run_dir), "--episodes", "2", "--set", "central", "--sim", "mujoco",
               "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert d["sim"] == "mujoco" and d["n"] == 2 and 0.0 <= d["success_rate"] <= 1.0


def test_simulate_in_mujoco_draws_with_mujoco(run_dir: Path, tmp_path: Path, capsys) -> None:
    png, gif = tmp_path / "ep.png", tmp_path / "ep.gif"
    rc = main(["simulate", str(run_dir), "--init", "0.1", "0.1", "0.3", "--seconds", "1",
               "--sim", "mujoco", "--png", str(png), "--gif", str(gif), "--json"])
    assert rc == 0
    d = json.loads(capsys.readouterr().out)
    assert d["sim"] == "mujoco" and {"x_err", "theta_err", "renderer"} <= set(d)
    assert png.read_bytes()[:4] == b"\x89PNG" and gif.read_bytes()[:3] == b"GIF"


def test_mujoco_builds_the_presets_world_not_its_fitted_model(monkeypatch):
    """A preset trained on parameters fitted to MuJoCo is evaluated in the physical world."""
    pytest.importorskip("mujoco")
    import types

    import ttdp.sim.mujoco as mj_sim
    from ttdp.run_dir import evaluate_run
    from ttdp.systems.pusher_slider.params import PAPER
    from ttdp.systems.pusher_slider.presets import get_train_preset

    seen = []

    class Stop(Exception):
        pass

    def fake(params, *a, **k):
        seen.append(params)
        raise Stop

    monkeypatch.setattr(mj_sim, "MujocoSimulator", fake)
    for name, want in (("quick_mujoco_fit", PAPER), ("quick", get_train_preset("quick").params)):
        run = types.SimpleNamespace(preset=get_train_preset(name), task=None)
        with pytest.raises(Stop):
            evaluate_run(lambda s: s, run, episodes=1, sim="mujoco")
        assert seen[-1] == want
    assert get_train_preset("quick_mujoco_fit").params != PAPER
