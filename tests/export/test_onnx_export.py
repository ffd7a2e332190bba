"""The ONNX export against COLMAP's learned-MVS interface: names and shapes, the inputs COLMAP prepares,
and agreement with the torch network on the same views."""
import json

import numpy as np
import onnx
import pytest
import torch

from dmvsnet.cli.main import main
from dmvsnet.data.mvs_folder import MVSFolderScene
from dmvsnet.export.colmap_contract import INPUT_NAMES, OUTPUT_NAMES, colmap_inputs, scaled_projection
from dmvsnet.export.onnx_export import export_onnx
from dmvsnet.inference.model import build_model
from dmvsnet.inference.onnx_backend import METADATA_KEY, OnnxRuntimeModel
from dmvsnet.inference.options import PredictOptions
from dmvsnet.inference.estimator import NetworkEstimator
from dmvsnet.synthetic.plane_scene import write_plane_scene as plane_scene
from dmvsnet.io import read_pfm

VIEWS = 5


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("onnx") / "dmvsnet.onnx"
    assert main(["-q", "export-onnx", "--num-views", str(VIEWS), "--out", str(out)]) == 0
    return out


def test_inputs_and_outputs_are_colmaps(exported):
    model = onnx.load(str(exported))
    onnx.checker.check_model(model, full_check=True)

    def dims(value):
        return [d.dim_param or d.dim_value for d in value.type.tensor_type.shape.dim]

    inputs = {i.name: dims(i) for i in model.graph.input}
    assert tuple(inputs) == INPUT_NAMES
    assert inputs["images"] == [1, VIEWS, 3, "height", "width"]
    for n in range(1, 5):
        assert inputs[f"source_from_reference_stage{n}"] == [1, VIEWS - 1, 4, 4]
    assert inputs["reference_inverse_intrinsics_stage1"] == [1, 3, 3]
    assert inputs["depth_values"] == [1, 192]
    assert [o.name for o in model.graph.output] == list(OUTPUT_NAMES)
    assert all(dims(o) == [1, "height", "width"] for o in model.graph.output)
    assert all(v.type.tensor_type.elem_type == onnx.TensorProto.FLOAT
               for v in list(model.graph.input) + list(model.graph.output))
    meta = json.loads({p.key: p.value for p in model.metadata_props}[METADATA_KEY])
    assert "synthetic" in json.dumps(meta["training"]).lower() and len(meta["weights"]) == 64


def test_colmap_inputs_follow_its_conventions():
    rng = np.random.default_rng(1)
    sizes = [(70, 100), (64, 90)]  # views may differ in size: the canvas fits the largest, up to 64
    images = [rng.integers(0, 256, s + (3,), dtype=np.uint8) for s in sizes]
    k = np.array([[80.0, 0.5, 50], [0, 82.0, 35], [0, 0, 1]])
    a = 0.1
    rot = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    e0, e1 = np.eye(4), np.eye(4)
    e0[:3, 3] = [0.3, -0.2, 1.0]
    e1[:3, :3], e1[:3, 3] = rot, [-5.0, 0.4, 2.0]
    x = colmap_inputs(images, [k, k], [e0, e1], 50.0, 250.0)
    assert x["images"].shape == (1, 2, 3, 128, 128)
    assert not (x["images"][0, 0, :, :70, :100] == 0).any()  # no uint8 pixel normalises to exactly 0
    assert (x["images"][0, 0, :, 70:] == 0).all() and (x["images"][0, 1, :, :, 90:] == 0).all()
    want = (images[0][5, 7] / 255 - [0.485, 0.456, 0.406]) / [0.229, 0.224, 0.225]
    np.testing.assert_allclose(x["images"][0, 0, :, 5, 7], want, rtol=1e-5)
    # stage n's matrix takes depth * (x, y, 1, 1/depth) of a reference pixel at scale s to the source
    world = np.array([3.0, -2.0, 140.0, 1.0])
    for n, s in enumerate((0.125, 0.25, 0.5, 1.0), 1):
        ref = scaled_projection(k, e0, s) @ world
        src = scaled_projection(k, e1, s) @ world
        depth = ref[2]
        mapped = x[f"source_from_reference_stage{n}"][0, 0].astype(np.float64) @ np.append(ref[:3], 1.0)
        np.testing.assert_allclose(mapped[:2] / mapped[2], src[:2] / src[2], rtol=1e-5)
        assert depth > 0
    k8 = k.copy()
    k8[:2] /= 8
    np.testing.assert_allclose(x["reference_inverse_intrinsics_stage1"][0] @ k8, np.eye(3), atol=1e-6)
    dv = x["depth_values"][0]
    assert dv.shape == (192,) and dv[0] == 50 and dv[-1] == 250
    assert np.allclose(np.diff(dv), 200 / 191, rtol=1e-4)


@pytest.mark.parametrize("size", [(96, 160), (224, 288)])
def test_onnxruntime_agrees_with_torch_predict(exported, tmp_path, size):
    folder = plane_scene(tmp_path / "plane", size)
    torch_net, opts = build_model(None, PredictOptions(num_views=VIEWS, max_h=size[0], max_w=size[1]), "cpu",
                                  prefer_stored=True)
    mo = opts.model
    scene = MVSFolderScene(folder, VIEWS, size[0], size[1], mo.num_depth, mo.interval_scale, mo.inverse_depth)
    assert scene.size == size  # not multiples of 64: COLMAP pads them
    ort_model = OnnxRuntimeModel(exported)
    for pair in scene.pairs[:2]:
        sample = scene.load(pair)
        want_d, want_c = NetworkEstimator(torch_net, torch.device("cpu")).estimate(sample)
        got_d, got_c = ort_model.estimate(sample)
        assert got_d.shape == want_d.shape == size
        for got, want in ((got_d, want_d), (got_c, want_c)):
            close = np.abs(got - want) <= 1e-4 * np.abs(want) + 1e-7
            assert close.mean() >= 0.999, (size, pair.ref, close.mean())
        assert (want_d > 0).all()


def test_predict_cli_runs_the_onnx_file(exported, tmp_path):
    folder = plane_scene(tmp_path / "data" / "plane", (96, 160))
    out = tmp_path / "out"
    args = ["-q", "predict", "--data", str(folder.parent), "--out", str(out), "--max-h", "96",
            "--max-w", "160"]
    assert main(args + ["--backend", "onnxruntime", "--checkpoint", str(exported)]) == 0
    assert main(args + ["--out", str(tmp_path / "torch")]) == 0
    for view in range(4):
        got = read_pfm(out / f"plane/depth_est/{view:08d}.pfm")
        want = read_pfm(tmp_path / f"torch/plane/depth_est/{view:08d}.pfm")
        assert (np.abs(got - want) <= 1e-4 * want).mean() >= 0.999
    assert main(args + ["--backend", "onnxruntime", "--checkpoint", str(exported), "--num-views", "3",
                        "--overwrite"]) == 2


def test_bad_requests_are_refused_before_work(tmp_path, caplog):
    assert main(["export-onnx", "--out", str(tmp_path / "model.pt")]) == 2
    assert "must be an .onnx file" in caplog.text
    (tmp_path / "m.onnx").write_bytes(b"not a model")
    assert main(["export-onnx", "--out", str(tmp_path / "m.onnx")]) == 2
    assert "exists" in caplog.text
    assert main(["predict", "--data", str(tmp_path), "--out", str(tmp_path / "o"),
                 "--backend", "onnxruntime"]) == 2
    assert "give it as --checkpoint" in caplog.text
    with pytest.raises(Exception, match="not a loadable ONNX model"):
        OnnxRuntimeModel(tmp_path / "m.onnx")


def test_export_refuses_one_view(tmp_path):
    net, _ = build_model(None, PredictOptions(fast=False), "cpu")
    with pytest.raises(Exception, match="at least 2"):
        export_onnx(net, 1, tmp_path / "x.onnx")
