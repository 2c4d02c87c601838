"""A PointPillars checkpoint's weights -> an ONNX graph of standard operators.

The graph (opset 17) covers everything between pillarisation and decoding:

* inputs ``pillar_features`` (P, 32, F) float32, F = 9 or 10 point features (see
  :mod:`.pillars`), and ``pillar_coords`` (P, 2) int64, each pillar's (row, column) in the grid;
* pillar encoder: MatMul + Add (Linear with its BatchNorm folded in) + Relu, ReduceMax over the
  points → ``pillar_embedding`` (P, 64);
* scatter: ScatterND into a zero canvas → ``bev_canvas`` (1, 64, rows, cols);
* backbone: three blocks of Conv (BatchNorm folded) + Relu → ``backbone_0..2``;
* neck: ConvTranspose (BatchNorm folded) + Relu per block → ``neck_0..2``, Concat → ``neck``;
* head: three 1×1 Conv → outputs ``cls_logits`` (1, A·C, h, w), ``box_deltas`` (1, A·7, h, w),
  ``dir_logits`` (1, A·2, h, w), raw (no sigmoid), A anchors per cell, C classes.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

from fusion_core.errors import ModelFileError
from fusion_core.io_utils import atomic_write_bytes
from fusion_core.sources.pointpillars.checkpoint import read_state_dict
from fusion_core.sources.pointpillars.config import FORMATS, INPUTS, OUTPUTS, PointPillarsConfig
from fusion_core.sources.pointpillars.pillars import FEATURE_SETS, FEATURES_9

OPSET = 17
#: BatchNorm epsilon of every layer in both repositories
BN_EPS = 1e-3
#: the stride of each backbone block's first convolution in both repositories
BACKBONE_STRIDE = 2

# state_dict key patterns per format: encoder linear + norm, backbone, neck, head prefixes
_KEYS = {
    "zhulf0804": {
        "encoder": "pillar_encoder.conv.weight",
        "encoder_bn": "pillar_encoder.bn",
        "backbone": "backbone.multi_blocks",
        "neck": "neck.decoder_blocks",
        "head": "head",
    },
    "mmdet3d": {
        "encoder": "voxel_encoder.pfn_layers.0.linear.weight",
        "encoder_bn": "voxel_encoder.pfn_layers.0.norm",
        "backbone": "backbone.blocks",
        "neck": "neck.deblocks",
        "head": "bbox_head",
    },
}


@dataclass(frozen=True, slots=True)
class BatchNorm:
    """Inference-time BatchNorm parameters, each (C,)."""

    weight: np.ndarray
    bias: np.ndarray
    running_mean: np.ndarray
    running_var: np.ndarray

    def scale_shift(self) -> tuple[np.ndarray, np.ndarray]:
        """(scale, shift), both (C,) float64: BN(x) = scale · x + shift."""
        variance = self.running_var.astype(np.float64)
        scale = self.weight.astype(np.float64) / np.sqrt(variance + BN_EPS)
        return scale, self.bias - self.running_mean * scale


@dataclass(frozen=True, slots=True)
class Layer:
    """A bias-free (transposed) convolution or linear layer followed by BatchNorm and ReLU."""

    weight: np.ndarray
    norm: BatchNorm
    stride: int = 1


@dataclass(frozen=True, slots=True)
class NetworkWeights:
    """The weights of one PointPillars network, independent of the checkpoint's key names.

    ``encoder``: weight (64, F) for F = 9 or 10 point features. ``backbone``: blocks of 3×3
    Conv layers, weight (O, I, 3, 3). ``neck``: one ConvTranspose per block, weight
    (I, O, k, k), stride k. ``head``: name -> (weight (O, 384, 1, 1), bias (O,)) for ``cls``,
    ``reg`` and ``dir``.
    """

    encoder: Layer
    backbone: tuple[tuple[Layer, ...], ...]
    neck: tuple[Layer, ...]
    head: dict[str, tuple[np.ndarray, np.ndarray]]

    @property
    def feature_names(self) -> tuple[str, ...]:
        """The point features the encoder takes (its input width picks the set)."""
        return FEATURE_SETS[self.encoder.weight.shape[1]]


def detect_format(state_dict: dict[str, np.ndarray], path: Path) -> str:
    """The checkpoint layout ("zhulf0804" or "mmdet3d") its key names reveal."""
    for name, keys in _KEYS.items():
        if keys["encoder"] in state_dict:
            return name
    expected = " or ".join(repr(keys["encoder"]) for keys in _KEYS.values())
    raise ModelFileError(path, f"not a PointPillars state_dict: no key {expected}")


def network_weights(
    state_dict: dict[str, np.ndarray], checkpoint_format: str, path: Path
) -> NetworkWeights:
    """Collect the network's weights from a state_dict of ``checkpoint_format``'s key names.

    A missing key or a tensor of the wrong rank raises :class:`ModelFileError` naming ``path``
    and the key.
    """
    keys = _KEYS[checkpoint_format]

    def tensor(key: str, ndim: int) -> np.ndarray:
        if key not in state_dict:
            raise ModelFileError(
                path, f"missing key {key!r} of the {checkpoint_format} PointPillars state_dict"
            )
        value = np.asarray(state_dict[key], np.float32)
        if value.ndim != ndim:
            raise ModelFileError(path, f"{key!r} has shape {value.shape}, expected {ndim} dims")
        return value

    def norm(prefix: str) -> BatchNorm:
        return BatchNorm(*(tensor(f"{prefix}.{n}", 1) for n in BatchNorm.__slots__))

    encoder_weight = tensor(keys["encoder"], 3 if checkpoint_format == "zhulf0804" else 2)
    encoder = Layer(encoder_weight.reshape(len(encoder_weight), -1), norm(keys["encoder_bn"]))
    widths = (len(FEATURES_9),) if checkpoint_format == "zhulf0804" else tuple(FEATURE_SETS)
    if encoder.weight.shape[1] not in widths:
        raise ModelFileError(
            path,
            f"{keys['encoder']!r} takes {encoder.weight.shape[1]} point features, expected "
            f"{' or '.join(map(str, widths))}",
        )

    blocks = []
    for i in range(_count(state_dict, lambda i: f"{keys['backbone']}.{i}.0.weight")):
        prefix = f"{keys['backbone']}.{i}"
        depth = _count(state_dict, lambda j, p=prefix: f"{p}.{3 * j}.weight")
        blocks.append(
            tuple(
                Layer(
                    tensor(f"{prefix}.{3 * j}.weight", 4),
                    norm(f"{prefix}.{3 * j + 1}"),
                    BACKBONE_STRIDE if j == 0 else 1,
                )
                for j in range(depth)
            )
        )
    if not blocks:
        tensor(f"{keys['backbone']}.0.0.weight", 4)  # raises: the backbone is missing
    neck = []
    for i in range(len(blocks)):
        weight = tensor(f"{keys['neck']}.{i}.0.weight", 4)
        neck.append(Layer(weight, norm(f"{keys['neck']}.{i}.1"), weight.shape[2]))
    head = {}
    for name, key in (("cls", "cls"), ("reg", "reg"), ("dir", "dir_cls")):
        prefix = f"{keys['head']}.conv_{key}"
        head[name] = (tensor(f"{prefix}.weight", 4), tensor(f"{prefix}.bias", 1))
    return NetworkWeights(encoder, tuple(blocks), tuple(neck), head)


def _count(state_dict: dict, key_of) -> int:
    n = 0
    while key_of(n) in state_dict:
        n += 1
    return n


def check_against_config(weights: NetworkWeights, config: PointPillarsConfig, path: Path) -> None:
    """Raise :class:`ModelFileError` when the weights do not fit the config's grid and anchors."""
    n_anchors, n_classes = config.anchors_per_cell, len(config.anchor_classes)
    expected = {"cls": n_anchors * n_classes, "reg": n_anchors * 7, "dir": n_anchors * 2}
    for name, channels in expected.items():
        got = weights.head[name][0].shape[0]
        if got != channels:
            raise ModelFileError(
                path,
                f"head conv_{name} has {got} output channels, expected {channels} "
                f"({n_anchors} anchors per cell, {n_classes} classes)",
            )
    rows, cols = config.grid_shape
    stride = 1
    for up in weights.neck:
        stride *= BACKBONE_STRIDE
        if stride != config.head_stride * up.stride:
            raise ModelFileError(path, "neck upsampling does not bring the blocks to one scale")
    if rows % stride or cols % stride:
        raise ModelFileError(path, f"the {rows}×{cols} grid is not divisible by stride {stride}")


def build_onnx(
    weights: NetworkWeights, config: PointPillarsConfig, box_convention: str
) -> onnx.ModelProto:
    """The network as an ONNX model (module docstring), with its setup in the metadata."""
    graph = _GraphBuilder()
    rows, cols = config.grid_shape
    channels = weights.encoder.weight.shape[0]

    scale, shift = weights.encoder.norm.scale_shift()
    encoder_weight = graph.const((weights.encoder.weight * scale[:, None]).T)  # (9, 64)
    features_input, coords_input = INPUTS
    x = graph.node("MatMul", [features_input, encoder_weight])
    x = graph.node("Relu", [graph.node("Add", [x, graph.const(shift)])])
    embedding = graph.node("ReduceMax", [x], "pillar_embedding", axes=[1], keepdims=0)
    zeros = graph.node(
        "ConstantOfShape",
        [graph.const(np.array([rows, cols, channels], np.int64))],
        value=numpy_helper.from_array(np.zeros(1, np.float32)),
    )
    canvas = graph.node("ScatterND", [zeros, coords_input, embedding])
    canvas = graph.node("Transpose", [canvas], perm=[2, 0, 1])
    x = graph.node("Unsqueeze", [canvas, graph.const(np.array([0], np.int64))], "bev_canvas")

    upsampled = []
    for i, (block, up) in enumerate(zip(weights.backbone, weights.neck, strict=True)):
        for j, layer in enumerate(block):
            name = f"backbone_{i}" if j == len(block) - 1 else None
            x = graph.conv_bn_relu("Conv", x, layer, name, pads=[1, 1, 1, 1])
        upsampled.append(graph.conv_bn_relu("ConvTranspose", x, up, f"neck_{i}"))
    neck = graph.node("Concat", upsampled, "neck", axis=1)
    for output, key in zip(OUTPUTS, ("cls", "reg", "dir"), strict=True):
        weight, bias = weights.head[key]
        graph.node("Conv", [neck, graph.const(weight), graph.const(bias)], output)

    inputs = [
        helper.make_tensor_value_info(
            features_input,
            TensorProto.FLOAT,
            ["pillars", config.max_points_per_pillar, len(weights.feature_names)],
        ),
        helper.make_tensor_value_info(coords_input, TensorProto.INT64, ["pillars", 2]),
    ]
    head_rows, head_cols = config.head_shape
    outputs = [
        helper.make_tensor_value_info(
            name, TensorProto.FLOAT, [1, weights.head[key][0].shape[0], head_rows, head_cols]
        )
        for name, key in zip(OUTPUTS, ("cls", "reg", "dir"), strict=True)
    ]
    model = helper.make_model(
        helper.make_graph(graph.nodes, "pointpillars", inputs, outputs, graph.initializers),
        opset_imports=[helper.make_opsetid("", OPSET)],
        producer_name="fusion-review convert-pointpillars",
        ir_version=8,
    )
    helper.set_model_props(model, model_metadata(config, box_convention, weights.feature_names))
    return model


def model_metadata(
    config: PointPillarsConfig, box_convention: str, feature_names: tuple[str, ...]
) -> dict[str, str]:
    """The ONNX metadata the PointPillars source checks its config against."""
    return {
        "fusion_review.model": "pointpillars",
        "box_convention": box_convention,
        "class_names": json.dumps(list(config.class_names)),
        "point_range_m": json.dumps(list(config.point_range_m)),
        "voxel_size_m": json.dumps(list(config.voxel_size_m)),
        "max_points_per_pillar": str(config.max_points_per_pillar),
        "point_features": json.dumps(list(feature_names)),
    }


class _GraphBuilder:
    """Collects nodes and initializers, naming intermediate values uniquely."""

    def __init__(self):
        self.nodes: list[onnx.NodeProto] = []
        self.initializers: list[onnx.TensorProto] = []

    def const(self, array: np.ndarray) -> str:
        name = f"w{len(self.initializers)}"
        dtype = np.int64 if array.dtype.kind in "iu" else np.float32
        self.initializers.append(numpy_helper.from_array(np.ascontiguousarray(array, dtype), name))
        return name

    def node(self, op: str, inputs: list[str], output: str | None = None, **attributes) -> str:
        output = output or f"{op.lower()}_{len(self.nodes)}"
        self.nodes.append(helper.make_node(op, inputs, [output], **attributes))
        return output

    def conv_bn_relu(self, op: str, x: str, layer: Layer, output: str | None, **attributes) -> str:
        scale, shift = layer.norm.scale_shift()
        kernel = layer.weight.shape[2]
        if op == "Conv":  # weight (O, I, k, k)
            weight = layer.weight * scale[:, None, None, None]
        else:  # ConvTranspose weight (I, O, k, k)
            weight = layer.weight * scale[None, :, None, None]
        x = self.node(
            op,
            [x, self.const(weight), self.const(shift)],
            kernel_shape=[kernel, kernel],
            strides=[layer.stride, layer.stride],
            **attributes,
        )
        return self.node("Relu", [x], output)


def convert_checkpoint(
    checkpoint: str | Path,
    out: str | Path,
    checkpoint_format: str | None = None,
    config: PointPillarsConfig | None = None,
) -> Path:
    """Read a PointPillars ``.pth`` (no torch needed), write its ONNX network to ``out``.

    ``checkpoint_format`` is one of :data:`~.config.FORMATS`, or None to tell it from the keys.
    """
    checkpoint, config = Path(checkpoint), config or PointPillarsConfig()
    state_dict = read_state_dict(checkpoint)
    checkpoint_format = checkpoint_format or detect_format(state_dict, checkpoint)
    if checkpoint_format not in FORMATS:
        raise ModelFileError(
            checkpoint,
            f"unknown checkpoint format {checkpoint_format!r}; expected one of {FORMATS}",
        )
    weights = network_weights(state_dict, checkpoint_format, checkpoint)
    check_against_config(weights, config, checkpoint)
    model = build_onnx(weights, config, checkpoint_format)
    onnx.checker.check_model(model)
    return atomic_write_bytes(out, model.SerializeToString())
