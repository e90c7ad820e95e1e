"""The .ttdp policy file: round trip, one-line errors on corrupt, truncated, foreign and
future-version files, readable by the safetensors library, ONNX export checked against
onnxruntime (both optional)."""

from __future__ import annotations

import json
import struct

import pytest
import torch
from rt_helpers import PROJECTION, random_states, solution

from ttdp.runtime import PolicyFileError, PolicyRuntime, export_onnx, export_solution
from ttdp.runtime.fileformat import read_policy_file


@pytest.fixture(scope="module")
def policy_file(tmp_path_factory):
    f = tmp_path_factory.mktemp("ff") / "p.ttdp"
    sol = solution(seed=3)
    export_solution(sol, f, projection=PROJECTION, source={"note": "test"})
    return f, sol


def test_round_trip_gives_the_same_runtime(policy_file):
    f, sol = policy_file
    rt = PolicyRuntime.load(f)
    mem = PolicyRuntime.from_solution(sol, projection=PROJECTION)
    x = random_states(3000, seed=8)
    assert torch.equal(rt.act(x), mem.act(x))
    assert rt.meta["source"] == {"note": "test"} and rt.meta["format"] == "ttdp.policy"
    assert rt.meta["state_order"] == list(sol.state_order)
    for a, b in zip(rt.cores, sol.A.cores, strict=True):
        assert torch.equal(a, b)


def _one_line_error(path, match: str) -> None:
    with pytest.raises(PolicyFileError, match=match) as e:
        PolicyRuntime.load(path)
    assert "\n" not in str(e.value)


def test_corrupt_truncated_and_missing_files(policy_file, tmp_path):
    f, _ = policy_file
    raw = bytearray(f.read_bytes())
    flipped = tmp_path / "flip.ttdp"
    raw[-5] ^= 0xFF
    flipped.write_bytes(bytes(raw))
    _one_line_error(flipped, "checksum")
    cut = tmp_path / "cut.ttdp"
    cut.write_bytes(f.read_bytes()[:-100])
    _one_line_error(cut, "checksum")
    short = tmp_path / "short.ttdp"
    short.write_bytes(f.read_bytes()[:40])
    _one_line_error(short, "header|ttdp metadata")
    _one_line_error(tmp_path / "none.ttdp", "cannot read")


def test_foreign_files(tmp_path):
    pt = tmp_path / "solution.pt"
    torch.save({"a": torch.zeros(3)}, pt)
    _one_line_error(pt, "not a valid ttdp policy file")
    js = tmp_path / "x.json"
    js.write_text(json.dumps({"format": "ttdp.policy"}))
    _one_line_error(js, "not a valid ttdp policy file")
    # a well-formed safetensors file without ttdp metadata
    head = json.dumps({"w": {"dtype": "F64", "shape": [2], "data_offsets": [0, 16]}}).encode()
    st = tmp_path / "other.safetensors"
    st.write_bytes(struct.pack("<Q", len(head)) + head + bytes(16))
    _one_line_error(st, "no ttdp metadata")


def test_future_version_is_refused(policy_file, tmp_path):
    f, _ = policy_file
    raw = f.read_bytes()
    (h,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8 : 8 + h])
    meta = json.loads(header["__metadata__"]["ttdp"])
    meta["version"] = 99
    header["__metadata__"]["ttdp"] = json.dumps(meta)
    hb = json.dumps(header).encode()
    g = tmp_path / "v99.ttdp"
    g.write_bytes(struct.pack("<Q", len(hb)) + hb + raw[8 + h :])
    _one_line_error(g, "version 99")


def test_inconsistent_content_is_refused(policy_file, tmp_path):
    f, _ = policy_file
    raw = f.read_bytes()
    (h,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8 : 8 + h])
    meta = json.loads(header["__metadata__"]["ttdp"])
    meta["state_order"] = [0, 0, 1, 2]
    header["__metadata__"]["ttdp"] = json.dumps(meta)
    hb = json.dumps(header).encode()
    g = tmp_path / "bad.ttdp"
    g.write_bytes(struct.pack("<Q", len(hb)) + hb + raw[8 + h :])
    _one_line_error(g, "inconsistent content")


def test_the_safetensors_library_reads_the_file(policy_file):
    st = pytest.importorskip("safetensors")
    from safetensors.torch import load_file

    f, sol = policy_file
    tensors = load_file(str(f))
    assert sorted(tensors) == [f"core.{k}" for k in range(sol.A.d)]
    for k, c in enumerate(sol.A.cores):
        assert torch.equal(tensors[f"core.{k}"], c)
    with st.safe_open(str(f), framework="pt") as h:
        meta = json.loads(h.metadata()["ttdp"])
    assert meta == read_policy_file(f).meta


@pytest.mark.parametrize("dtype,gemm", [(torch.float64, 48), (torch.float32, 48),
                                        (torch.float64, 0)])
def test_onnx_model_matches_runtime(policy_file, tmp_path, dtype, gemm):
    pytest.importorskip("onnx")
    ort = pytest.importorskip("onnxruntime")
    f, _ = policy_file
    rt = PolicyRuntime.load(f)
    model = tmp_path / "p.onnx"
    export_onnx(rt, model, dtype=dtype, gemm_max_nodes=gemm)
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = 1
    sess = ort.InferenceSession(str(model), opts, providers=["CPUExecutionProvider"])
    x = random_states(5000, seed=9).to(dtype)
    acts, index = sess.run(None, {"states": x.numpy()})
    want = rt.act(x)
    same = (torch.from_numpy(acts) == want).all(1)
    if dtype == torch.float64:
        assert bool(same.all())
    else:  # float32: only near-ties may differ
        s = rt.scores(x.double())
        gap = s.max(1).values - s.gather(1, torch.from_numpy(index)[:, None])[:, 0]
        assert bool((gap[~same] <= 1e-4 * s.abs().max(1).values[~same]).all())
        assert int((~same).sum()) <= 10
    assert torch.equal(rt.action_table.to(dtype)[torch.from_numpy(index)], torch.from_numpy(acts))
