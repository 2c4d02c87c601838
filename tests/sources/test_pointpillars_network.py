"""The PointPillars converter: a random-weight checkpoint in zhulf0804's layout (saved by torch),
converted without torch, run on a real KITTI scan and checked stage by stage against an
independent numpy forward pass, with torch's own forward as a third opinion."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import zipfile

import numpy as np
import onnx
import onnxruntime as ort
import pytest

from fusion_core.errors import ConfigError, ModelFileError
from fusion_core.geometry import boxes_lidar_bottom_to_rect, boxes_rect_to_lidar_bottom
from fusion_core.kitti import KittiDataset, read_velodyne
from fusion_core.model import Frame
from fusion_core.sources import lidar_source
from fusion_core.sources.pointpillars import (
    PointPillarsConfig,
    PointPillarsSource,
    corners_reach_image,
)
from fusion_core.sources.pointpillars.checkpoint import read_state_dict
from fusion_core.sources.pointpillars.config import INPUTS, OUTPUTS
from fusion_core.sources.pointpillars.onnx_export import convert_checkpoint
from fusion_core.sources.pointpillars.pillars import FEATURES_10, pillarise

torch = pytest.importorskip("torch", reason="torch (a dev dependency) builds the test checkpoints")
nn = torch.nn

EPS = 1e-3
STAGES = ("pillar_embedding", "bev_canvas", "backbone_0", "backbone_1", "backbone_2", "neck")


def conv_bn_relu(conv):
    return [conv, nn.BatchNorm2d(conv.out_channels, eps=EPS), nn.ReLU()]


class PillarEncoder(nn.Module):
    def __init__(self):
        super().__init__()
        self.conv = nn.Conv1d(9, 64, 1, bias=False)
        self.bn = nn.BatchNorm1d(64, eps=EPS)


class Backbone(nn.Module):
    def __init__(self):
        super().__init__()
        blocks, width = [], 64
        for channels, depth in ((64, 3), (128, 5), (256, 5)):
            layers = conv_bn_relu(nn.Conv2d(width, channels, 3, 2, 1, bias=False))
            for _ in range(depth):
                layers += conv_bn_relu(nn.Conv2d(channels, channels, 3, 1, 1, bias=False))
            blocks.append(nn.Sequential(*layers))
            width = channels
        self.multi_blocks = nn.ModuleList(blocks)


class Neck(nn.Module):
    def __init__(self):
        super().__init__()
        self.decoder_blocks = nn.ModuleList(
            nn.Sequential(*conv_bn_relu(nn.ConvTranspose2d(width, 128, k, k, bias=False)))
            for width, k in ((64, 1), (128, 2), (256, 4))
        )


class Head(nn.Module):
    def __init__(self):
        super().__init__()
        self.conv_cls = nn.Conv2d(384, 18, 1)
        self.conv_reg = nn.Conv2d(384, 42, 1)
        self.conv_dir_cls = nn.Conv2d(384, 12, 1)


class ZhulfPointPillars(nn.Module):
    """The network of zhulf0804/PointPillars with its module names (so its state_dict keys)."""

    def __init__(self):
        super().__init__()
        self.pillar_encoder = PillarEncoder()
        self.backbone = Backbone()
        self.neck = Neck()
        self.head = Head()

    def forward(self, features, coords, grid_shape):
        x = self.pillar_encoder.conv(features.permute(0, 2, 1))
        embedding = torch.relu(self.pillar_encoder.bn(x)).max(dim=2).values
        canvas = torch.zeros(64, *grid_shape)
        canvas[:, coords[:, 0], coords[:, 1]] = embedding.T
        x, stages = canvas[None], {"pillar_embedding": embedding, "bev_canvas": canvas[None]}
        upsampled = []
        for i, (block, up) in enumerate(
            zip(self.backbone.multi_blocks, self.neck.decoder_blocks, strict=True)
        ):
            x = block(x)
            stages[f"backbone_{i}"] = x
            upsampled.append(up(x))
        neck = stages["neck"] = torch.cat(upsampled, dim=1)
        head = (self.head.conv_cls, self.head.conv_reg, self.head.conv_dir_cls)
        return {**stages, **{name: conv(neck) for name, conv in zip(OUTPUTS, head, strict=True)}}


def randomise(model: nn.Module, seed: int) -> nn.Module:
    """Random weights and BatchNorm statistics that keep activations of order one."""
    generator = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for module in model.modules():
            if isinstance(module, nn.Conv1d | nn.Conv2d | nn.ConvTranspose2d):
                # a stride-k, k×k transposed conv feeds each output from C_in inputs
                transposed = isinstance(module, nn.ConvTranspose2d)
                fan_in = module.weight.shape[0] if transposed else module.weight[0].numel()
                std = (2.0 / fan_in) ** 0.5
                module.weight.copy_(torch.randn(module.weight.shape, generator=generator) * std)
                if module.bias is not None:
                    module.bias.copy_(torch.randn(module.bias.shape, generator=generator) * 0.5)
            elif isinstance(module, nn.BatchNorm1d | nn.BatchNorm2d):
                n = module.num_features
                module.weight.copy_(0.5 + torch.rand(n, generator=generator))
                module.bias.copy_(torch.randn(n, generator=generator) * 0.1)
                module.running_mean.copy_(torch.randn(n, generator=generator) * 0.1)
                module.running_var.copy_(0.5 + torch.rand(n, generator=generator))
    return model.eval()


@pytest.fixture(scope="module")
def torch_model():
    return randomise(ZhulfPointPillars(), seed=3)


@pytest.fixture(scope="module")
def checkpoint(torch_model, tmp_path_factory):
    path = tmp_path_factory.mktemp("pointpillars") / "epoch_160.pth"
    torch.save(torch_model.state_dict(), path)  # a bare state_dict, as zhulf0804's train.py
    return path


@pytest.fixture(scope="module")
def onnx_path(checkpoint):
    return convert_checkpoint(checkpoint, checkpoint.with_name("pointpillars.onnx"))


@pytest.fixture(scope="module")
def pillars(kitti_root):
    points = read_velodyne(kitti_root / "training" / "velodyne" / "000008.bin")
    return pillarise(points, PointPillarsConfig())


@pytest.fixture(scope="module")
def onnx_stages(onnx_path, pillars):
    """Every stage of the converted graph on the real scan (intermediates exposed as outputs)."""
    model = onnx.load(onnx_path)
    for name in STAGES:
        model.graph.output.append(
            onnx.helper.make_tensor_value_info(name, onnx.TensorProto.FLOAT, None)
        )
    session = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    names = [o.name for o in session.get_outputs()]
    feeds = {"pillar_features": pillars.features, "pillar_coords": pillars.coords}
    return dict(zip(names, session.run(names, feeds), strict=True))


# ---- the independent numpy forward pass (unfolded BatchNorm, im2col convolutions) ----


def batch_norm(x: np.ndarray, weights: dict, prefix: str, axis: int) -> np.ndarray:
    shape = [1] * x.ndim
    shape[axis] = -1

    def p(name):
        return weights[f"{prefix}.{name}"].reshape(shape)

    return (x - p("running_mean")) / np.sqrt(p("running_var") + EPS) * p("weight") + p("bias")


def conv2d(x: np.ndarray, weight: np.ndarray, stride: int, pad: int) -> np.ndarray:
    """(C, H, W) * (O, C, k, k) -> (O, H', W')."""
    k = weight.shape[2]
    padded = np.pad(x, ((0, 0), (pad, pad), (pad, pad)))
    windows = np.lib.stride_tricks.sliding_window_view(padded, (k, k), axis=(1, 2))
    windows = windows[:, ::stride, ::stride]  # (C, H', W', k, k)
    return np.tensordot(weight, windows, axes=([1, 2, 3], [0, 3, 4]))


def conv_transpose2d(x: np.ndarray, weight: np.ndarray) -> np.ndarray:
    """(C, H, W) * (C, O, k, k) with stride k -> (O, H·k, W·k)."""
    _, out, k, _ = weight.shape
    y = np.tensordot(x, weight, axes=([0], [0]))  # (H, W, O, k, k)
    h, w = x.shape[1:]
    return y.transpose(2, 0, 3, 1, 4).reshape(out, h * k, w * k)


def numpy_forward(weights: dict, features: np.ndarray, coords: np.ndarray, grid_shape) -> dict:
    relu = lambda a: np.maximum(a, 0)  # noqa: E731
    x = features @ weights["pillar_encoder.conv.weight"][:, :, 0].T  # (P, 32, 64)
    embedding = relu(batch_norm(x, weights, "pillar_encoder.bn", axis=2)).max(axis=1)
    canvas = np.zeros((64, *grid_shape), np.float32)
    canvas[:, coords[:, 0], coords[:, 1]] = embedding.T
    stages = {"pillar_embedding": embedding, "bev_canvas": canvas[None]}
    x, upsampled = canvas, []
    for i in range(3):
        j = 0
        while f"backbone.multi_blocks.{i}.{j}.weight" in weights:
            prefix = f"backbone.multi_blocks.{i}"
            x = conv2d(x, weights[f"{prefix}.{j}.weight"], 2 if j == 0 else 1, 1)
            x = relu(batch_norm(x, weights, f"{prefix}.{j + 1}", axis=0))
            j += 3
        stages[f"backbone_{i}"] = x[None]
        up = conv_transpose2d(x, weights[f"neck.decoder_blocks.{i}.0.weight"])
        upsampled.append(relu(batch_norm(up, weights, f"neck.decoder_blocks.{i}.1", axis=0)))
    neck = np.concatenate(upsampled)
    stages["neck"] = neck[None]
    for output, key in zip(OUTPUTS, ("cls", "reg", "dir_cls"), strict=True):
        weight, bias = weights[f"head.conv_{key}.weight"], weights[f"head.conv_{key}.bias"]
        stages[output] = (np.tensordot(weight[:, :, 0, 0], neck, axes=1) + bias[:, None, None])[
            None
        ]
    return stages


def assert_close(actual: np.ndarray, expected: np.ndarray, name: str) -> None:
    """Equal up to float32 accumulation: 1e-4 of the stage's largest magnitude."""
    assert actual.shape == expected.shape, name
    scale = float(np.abs(expected).max())
    assert scale > 0, f"{name} is all zeros: the test would not see a wrong weight"
    error = float(np.abs(actual - expected).max())
    assert error <= 1e-4 * scale, f"{name}: max error {error:.3g} vs scale {scale:.3g}"


def test_checkpoint_reads_back_without_torch(checkpoint, torch_model):
    state_dict = read_state_dict(checkpoint)
    expected = torch_model.state_dict()
    assert set(state_dict) == set(expected)
    for key, tensor in expected.items():
        np.testing.assert_array_equal(state_dict[key], tensor.numpy(), err_msg=key)
    assert state_dict["pillar_encoder.conv.weight"].shape == (64, 9, 1)
    assert state_dict["backbone.multi_blocks.2.15.weight"].shape == (256, 256, 3, 3)


def test_converter_does_not_import_torch(checkpoint, tmp_path):
    code = (
        "import sys; sys.modules['torch'] = None\n"  # any import of torch now fails
        "from fusion_core.sources.pointpillars.onnx_export import convert_checkpoint\n"
        f"convert_checkpoint({str(checkpoint)!r}, {str(tmp_path / 'm.onnx')!r})\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
    model = onnx.load(tmp_path / "m.onnx")
    ops = {node.op_type for node in model.graph.node}
    assert ops <= {
        "MatMul", "Add", "Relu", "ReduceMax", "ConstantOfShape", "ScatterND", "Transpose",
        "Unsqueeze", "Conv", "ConvTranspose", "Concat",
    }  # fmt: skip
    assert [o.name for o in model.graph.output] == list(OUTPUTS)


def test_every_stage_matches_numpy_and_torch(onnx_stages, checkpoint, torch_model, pillars):
    weights = read_state_dict(checkpoint)
    rows, cols = PointPillarsConfig().grid_shape
    expected = numpy_forward(weights, pillars.features, pillars.coords, (rows, cols))
    with torch.no_grad():
        torch_stages = torch_model(
            torch.from_numpy(pillars.features), torch.from_numpy(pillars.coords), (rows, cols)
        )
    assert onnx_stages["cls_logits"].shape == (1, 18, 248, 216)
    assert onnx_stages["box_deltas"].shape == (1, 42, 248, 216)
    assert onnx_stages["dir_logits"].shape == (1, 12, 248, 216)
    for name in (*STAGES, *OUTPUTS):
        assert_close(onnx_stages[name], expected[name], f"onnx vs numpy {name}")
        assert_close(torch_stages[name].numpy(), expected[name], f"torch vs numpy {name}")
    # the canvas holds exactly the scan's pillars
    occupied = np.abs(onnx_stages["bev_canvas"][0]).sum(axis=0) > 0
    assert occupied.sum() <= len(pillars) and occupied[tuple(pillars.coords.T)].mean() > 0.99


def test_source_returns_rect_boxes_of_the_lidar_detections(onnx_path, kitti_root):
    frame = KittiDataset(kitti_root).frame("000008")
    source = lidar_source(f"pointpillars:{onnx_path}")
    assert isinstance(source, PointPillarsSource)
    boxes = source(frame)
    lidar = source.detect_lidar(frame.points_velo)
    assert 0 < len(boxes) <= len(lidar) <= 50  # random weights still give confident anchors
    assert set(boxes.class_name) <= {"Pedestrian", "Cyclist", "Car"}
    assert np.all(boxes.score > 0.1) and np.all(np.diff(boxes.score) <= 0)
    # each rect box is one of the LiDAR-frame detections, converted
    back = boxes_rect_to_lidar_bottom(boxes.array7, frame.calib)
    distance = np.linalg.norm(back[:, None, :3] - lidar.boxes[None, :, :3], axis=2)
    nearest = distance.argmin(axis=1)
    assert np.all(distance.min(axis=1) < 1e-6)
    np.testing.assert_allclose(back[:, 3:], lidar.boxes[nearest, 3:], atol=1e-9)
    # exactly the detections the image filter keeps
    rect = boxes_lidar_bottom_to_rect(lidar.boxes, frame.calib)
    seen = corners_reach_image(rect, frame.calib.P2, frame.image_shape)
    np.testing.assert_array_equal(boxes.array7, rect[seen])


def test_a_scan_with_no_point_in_range_gives_no_boxes(onnx_path, kitti_root):
    frame = KittiDataset(kitti_root).frame("000008")
    behind = frame.points_velo[frame.points_velo[:, 0] < 0]  # all behind the sensor
    empty = Frame.from_arrays("000008", frame.calib, frame.image, behind)
    boxes = PointPillarsSource(onnx_path)(empty)
    assert len(behind) > 1000 and len(boxes) == 0 and boxes.array7.shape == (0, 7)


def test_source_spec_without_a_path_is_a_config_error():
    with pytest.raises(ConfigError, match="pointpillars:PATH.onnx"):
        lidar_source("pointpillars")


def test_a_non_onnx_model_file_names_the_expected_layout(tmp_path):
    path = tmp_path / "model.onnx"
    path.write_bytes(b"not a model")
    with pytest.raises(ModelFileError, match="pillar_features") as error:
        PointPillarsSource(path)
    assert str(path) in str(error.value)


def test_an_onnx_with_other_inputs_is_refused(models_dir):
    with pytest.raises(ModelFileError, match="expected inputs pillar_features, pillar_coords"):
        PointPillarsSource(models_dir / "yolov8n-seg-320-int8.onnx")


def test_a_file_that_is_not_a_zip_is_a_model_file_error(tmp_path):
    path = tmp_path / "epoch_160.pth"
    path.write_bytes(b"\x80\x02legacy pickle")
    with pytest.raises(ModelFileError, match="not a PyTorch zip checkpoint") as error:
        convert_checkpoint(path, tmp_path / "out.onnx")
    assert str(path) in str(error.value) and not (tmp_path / "out.onnx").exists()


def test_a_missing_key_is_named(torch_model, tmp_path):
    state_dict = dict(torch_model.state_dict())
    del state_dict["neck.decoder_blocks.1.1.running_var"]
    path = tmp_path / "broken.pth"
    torch.save(state_dict, path)
    with pytest.raises(ModelFileError, match="'neck.decoder_blocks.1.1.running_var'") as error:
        convert_checkpoint(path, tmp_path / "out.onnx")
    assert str(path) in str(error.value)


def test_a_state_dict_of_another_network_is_refused(tmp_path):
    path = tmp_path / "resnet.pth"
    torch.save(nn.Linear(3, 2).state_dict(), path)
    with pytest.raises(ModelFileError, match="not a PointPillars state_dict"):
        convert_checkpoint(path, tmp_path / "out.onnx")


def test_a_truncated_zip_is_a_model_file_error(checkpoint, tmp_path):
    path = tmp_path / "cut.pth"
    with zipfile.ZipFile(checkpoint) as source, zipfile.ZipFile(path, "w") as target:
        for name in source.namelist():
            if "/data/" not in name:  # drop the tensor bytes
                target.writestr(name, source.read(name))
    with pytest.raises(ModelFileError, match="tensor data"):
        read_state_dict(path)


def mmdet3d_state_dict(zhulf_state_dict: dict) -> dict:
    """The same weights under mmdetection3d's key names (Linear encoder, SECOND, SECONDFPN)."""
    renamed = {}
    for key, value in zhulf_state_dict.items():
        if key == "pillar_encoder.conv.weight":
            key, value = "voxel_encoder.pfn_layers.0.linear.weight", value[:, :, 0]
        key = key.replace("pillar_encoder.bn.", "voxel_encoder.pfn_layers.0.norm.")
        key = key.replace("backbone.multi_blocks.", "backbone.blocks.")
        key = key.replace("neck.decoder_blocks.", "neck.deblocks.")
        renamed[key.replace("head.", "bbox_head.", 1) if key.startswith("head.") else key] = value
    return renamed


def test_an_mmdet3d_checkpoint_converts_to_the_same_network(torch_model, onnx_path, tmp_path):
    path = tmp_path / "pointpillars_kitti-3class.pth"
    meta = {"config": "model = dict(type='PointPillars')", "epoch": 160, "extra": np.arange(3)}
    state_dict = mmdet3d_state_dict(torch_model.state_dict())
    torch.save({"meta": meta, "state_dict": state_dict, "optimizer": {"state": {}}}, path)
    converted = onnx.load(convert_checkpoint(path, tmp_path / "mmdet3d.onnx"))  # auto-detected
    reference = onnx.load(onnx_path)
    assert len(converted.graph.initializer) == len(reference.graph.initializer)
    for a, b in zip(converted.graph.initializer, reference.graph.initializer, strict=True):
        np.testing.assert_array_equal(
            onnx.numpy_helper.to_array(a), onnx.numpy_helper.to_array(b), err_msg=a.name
        )
    metadata = {p.key: p.value for p in converted.metadata_props}
    assert metadata["box_convention"] == "mmdet3d"


def test_an_mmdet3d_encoder_with_ten_features_gets_them(torch_model, tmp_path, kitti_root):
    """mmdetection3d's PillarFeatureNet with the pillar centre's z term: Linear(10, 64)."""
    state_dict = mmdet3d_state_dict(torch_model.state_dict())
    generator = torch.Generator().manual_seed(5)
    weight = torch.randn((64, 10), generator=generator) * 0.4
    state_dict["voxel_encoder.pfn_layers.0.linear.weight"] = weight
    path = tmp_path / "mmdet3d_10.pth"
    torch.save({"state_dict": state_dict}, path)
    onnx_file = convert_checkpoint(path, tmp_path / "mmdet3d_10.onnx", "mmdet3d")
    source = PointPillarsSource(onnx_file)
    assert source.feature_names == FEATURES_10

    encoder = tmp_path / "encoder.onnx"
    onnx.utils.extract_model(str(onnx_file), str(encoder), list(INPUTS), ["pillar_embedding"])
    session = ort.InferenceSession(str(encoder), providers=["CPUExecutionProvider"])
    points = read_velodyne(kitti_root / "training" / "velodyne" / "000008.bin")
    pillars = pillarise(points, source.config, FEATURES_10)
    feeds = {"pillar_features": pillars.features, "pillar_coords": pillars.coords}
    (embedding,) = session.run(None, feeds)
    weights = {k: v.numpy() for k, v in state_dict.items()}
    x = pillars.features @ weights["voxel_encoder.pfn_layers.0.linear.weight"].T
    norm = batch_norm(x, weights, "voxel_encoder.pfn_layers.0.norm", axis=2)
    assert_close(embedding, np.maximum(norm, 0).max(axis=1), "ten-feature pillar embedding")


class RunsAShellCommand:
    def __init__(self, command: str):
        self.command = command

    def __reduce__(self):
        return os.system, (self.command,)


def test_a_checkpoint_cannot_run_code(tmp_path):
    """The unpickler resolves no global but tensors and containers: os.system is never called."""
    marker = tmp_path / "ran"
    payload = pickle.dumps({"weight": RunsAShellCommand(f"touch {marker}")}, protocol=2)
    assert b"system" in payload  # plain pickle.loads would run the command
    path = tmp_path / "evil.pth"
    with zipfile.ZipFile(path, "w") as archive:
        archive.writestr("evil/data.pkl", payload)
    with pytest.raises(ModelFileError, match="no state_dict"):
        read_state_dict(path)
    assert not marker.exists()


def test_cli_converts_and_reports_bad_checkpoints(checkpoint, tmp_path, capsys):
    from fusion_core.cli import main

    out = tmp_path / "cli.onnx"
    assert main(["convert-pointpillars", str(checkpoint), str(out), "--format", "zhulf0804"]) == 0
    assert PointPillarsSource(out).convention == "zhulf0804"
    assert (
        main(
            [
                "convert-pointpillars",
                str(checkpoint),
                str(tmp_path / "x.onnx"),
                "--format",
                "mmdet3d",
            ]
        )
        == 2
    )
    error = capsys.readouterr().err.strip()
    assert "voxel_encoder.pfn_layers.0.linear.weight" in error and str(checkpoint) in error
    assert len(error.splitlines()) == 1


def test_cli_reports_an_output_path_it_cannot_write(checkpoint, tmp_path, capsys):
    from fusion_core.cli import main

    (tmp_path / "a_file").write_text("")
    for out, problem in (
        (tmp_path, "is a directory, not a file: it is not replaced"),
        (tmp_path / "a_file" / "x.onnx", f"cannot create its folder {tmp_path / 'a_file'}"),
    ):
        assert main(["convert-pointpillars", str(checkpoint), str(out)]) == 2
        error = capsys.readouterr().err
        assert error.startswith(f"fusion-review: error: {out}: {problem}")
        assert error.count("\n") == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]  # no temp file left
