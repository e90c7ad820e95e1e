"""TT files: round trips, and every kind of bad file raising TTFileError; atomic writes."""

from __future__ import annotations

import math
import os

import pytest
import torch

from ttdp._io import atomic_save, atomic_write_text
from ttdp.tt import (
    Axis,
    Grid,
    TTFileError,
    from_state,
    full,
    load,
    load_metadata,
    rand,
    round,
    save,
    to_state,
)


def grid3() -> Grid:
    return Grid.of(
        Axis.uniform(-1.0, 1.0, 4, name="x"),
        Axis.uniform(-math.pi, math.pi, 5, name="theta", periodic=True),
        Axis.discrete([0, 1, 3], name="face"),
    )


def sample(dtype=torch.float64):
    return rand(grid3(), [2, 3], generator=torch.Generator().manual_seed(0), dtype=dtype)


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_round_trip_with_grid_and_metadata(tmp_path, dtype):
    tt = sample(dtype)
    meta = {"solver": "ttdp", "iteration": 7, "eps": 1e-3, "names": ["a", "b"],
            "nested": {"k": None}}
    path = tmp_path / "v.tt"
    save(tt, path, metadata=meta)
    back = load(path)
    assert back.grid == tt.grid and back.dtype == dtype and back.ranks == tt.ranks
    for a, b in zip(tt.cores, back.cores, strict=True):
        assert torch.equal(a, b)
    assert load_metadata(path) == meta
    assert load_metadata(str(path)) == meta
    as32 = load(path, dtype=torch.float32)
    assert as32.dtype == torch.float32
    torch.testing.assert_close(full(as32), full(tt).float())


def test_no_grid_no_metadata_and_overwrite(tmp_path):
    tt = rand((3, 4), 2, generator=torch.Generator().manual_seed(1))
    path = tmp_path / "plain.tt"
    save(tt, path)
    assert load(path).grid is None and load_metadata(path) == {}
    tt2 = rand((5,), 1)
    save(tt2, path)
    assert load(path).shape == (5,)
    assert sorted(os.listdir(tmp_path)) == ["plain.tt"]  # no temp files left behind


def test_views_are_saved_compactly(tmp_path):
    # round() returns cores that are slices of SVD factors; the file must not hold the parents.
    big = rand((40, 40, 40), 30, generator=torch.Generator().manual_seed(2))
    small = round(big, 0.0, max_rank=2)
    path = tmp_path / "small.tt"
    save(small, path)
    assert os.path.getsize(path) < 20_000


def test_embedded_state(tmp_path):
    tt = sample()
    path = tmp_path / "ckpt.pt"
    atomic_save({"value": to_state(tt), "step": 3}, path)
    ck = torch.load(path, weights_only=True)
    back = from_state(ck["value"])
    assert back.grid == tt.grid
    torch.testing.assert_close(full(back), full(tt))


def test_missing_file(tmp_path):
    path = tmp_path / "nope.tt"
    with pytest.raises(TTFileError, match="nope.tt.*no such file"):
        load(path)
    with pytest.raises(TTFileError, match="no such file"):
        load_metadata(path)
    with pytest.raises(TTFileError, match="directory"):
        load(tmp_path)


def test_truncated_file(tmp_path):
    path = tmp_path / "cut.tt"
    save(sample(), path, metadata={"a": 1})
    data = path.read_bytes()
    for n in (0, 10, len(data) // 2, len(data) - 30):
        path.write_bytes(data[:n])
        with pytest.raises(TTFileError, match="cut.tt"):
            load(path)
        with pytest.raises(TTFileError, match="cut.tt"):
            load_metadata(path)


def test_garbage_file(tmp_path):
    path = tmp_path / "junk.tt"
    path.write_bytes(os.urandom(2000))
    with pytest.raises(TTFileError, match="junk.tt.*corrupt"):
        load(path)
    path.write_text("hello")
    with pytest.raises(TTFileError, match="junk.tt"):
        load(path)


def test_foreign_torch_files(tmp_path):
    path = tmp_path / "other.pt"
    torch.save(torch.ones(3), path)
    with pytest.raises(TTFileError, match="other.pt.*not a ttdp TT file"):
        load(path)
    torch.save({"weights": torch.ones(3)}, path)
    with pytest.raises(TTFileError, match="format"):
        load(path)
    torch.save({"x": Axis.uniform(0.0, 1.0, 3)}, path)  # arbitrary object: weights_only rejects
    with pytest.raises(TTFileError, match="other.pt"):
        load(path)


@pytest.mark.parametrize(
    "change, match",
    [
        (dict(version=2), "version 2.*newer"),
        (dict(version=0), "version 0"),
        (dict(version="1"), "version must be an int"),
        (dict(format="tntorch"), "format"),
        (dict(ranks=[1, 2, 2, 1]), "ranks"),
        (dict(shape=[4, 5, 4]), "shape"),
        (dict(grid={"axes": [{"nodes": [0.0]}]}), "grid"),
        (dict(grid="oops"), "grid"),
    ],
)
def test_wrong_version_format_or_inconsistent(tmp_path, change, match):
    state = to_state(sample())
    state.update(change)
    state["metadata"] = "{}"
    path = tmp_path / "bad.tt"
    torch.save(state, path)
    with pytest.raises(TTFileError, match=match):
        load(path)
    with pytest.raises(TTFileError, match="bad.tt"):
        load_metadata(path)
    with pytest.raises(TTFileError, match=match):
        from_state(state)


def test_inconsistent_cores(tmp_path):
    state = to_state(sample())
    for cores, match in (
        ([], "non-empty"),
        ([torch.ones(1, 4, 2), torch.ones(2, 5), torch.ones(3, 3, 1)], "core 1"),
        ([torch.ones(1, 4, 2), torch.ones(2, 5, 3), torch.full((3, 3, 1), math.nan)], "NaN"),
    ):
        bad = dict(state, cores=cores)
        with pytest.raises(TTFileError, match=match):
            from_state(bad)
    # Ranks recorded consistently but cores do not chain: caught by the TT checks.
    bad = dict(state, cores=[torch.ones(1, 4, 2), torch.ones(3, 5, 3), torch.ones(3, 3, 1)],
               ranks=[1, 2, 3, 1])
    with pytest.raises(TTFileError, match="left rank"):
        from_state(bad)
    with pytest.raises(TTFileError, match="dict"):
        from_state([1, 2])
    assert issubclass(TTFileError, ValueError)


def test_bad_metadata_writes_nothing(tmp_path):
    path = tmp_path / "m.tt"
    save(sample(), path, metadata={"ok": True})
    before = path.read_bytes()
    with pytest.raises(TypeError, match="metadata"):
        save(sample(), path, metadata={"t": torch.ones(2)})
    with pytest.raises(TypeError, match="metadata"):
        save(sample(), path, metadata={"x": float("nan")})
    with pytest.raises(TypeError, match="metadata"):
        save(sample(), path, metadata=[1, 2])
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["m.tt"]


def test_atomic_helpers(tmp_path):
    p = tmp_path / "a.txt"
    atomic_write_text("one", p)
    atomic_write_text("two\n", p)
    assert p.read_text() == "two\n"
    q = tmp_path / "obj.pt"
    atomic_save({"a": torch.arange(3)}, q)
    assert torch.equal(torch.load(q, weights_only=True)["a"], torch.arange(3))
    # A failing write (unpicklable object) leaves the old file and no temp file.
    with pytest.raises(Exception):  # noqa: B017 - pickle errors vary by type of object
        atomic_save({"f": lambda: 0}, q)
    assert torch.equal(torch.load(q, weights_only=True)["a"], torch.arange(3))
    assert sorted(os.listdir(tmp_path)) == ["a.txt", "obj.pt"]
    umask = os.umask(0)
    os.umask(umask)
    assert os.stat(q).st_mode & 0o777 == 0o666 & ~umask
    with pytest.raises(FileNotFoundError, match="does not exist"):
        atomic_write_text("x", tmp_path / "missing" / "x.txt")
    with pytest.raises(TypeError, match="text"):
        atomic_write_text(b"x", p)
