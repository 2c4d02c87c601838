"""Reading a PyTorch ``.pth`` checkpoint without torch.

Since PyTorch 1.6 ``torch.save`` writes a zip: ``PREFIX/data.pkl`` pickles the object with each
tensor as ``torch._utils._rebuild_tensor_v2(storage, offset, size, stride, ...)`` and each storage
as a persistent id ``("storage", torch.FloatStorage, key, device, numel)`` whose bytes are the
archive member ``PREFIX/data/KEY``. A restricted unpickler rebuilds tensors as numpy arrays and
never imports or calls anything else: other classes (optimizer state, configs in ``meta``)
become inert placeholders.
"""

from __future__ import annotations

import collections
import pickle
import zipfile
from pathlib import Path

import numpy as np

from fusion_core.errors import ModelFileError

_STORAGE_DTYPES = {
    "FloatStorage": np.float32,
    "DoubleStorage": np.float64,
    "HalfStorage": np.float16,
    "BFloat16Storage": "bfloat16",
    "LongStorage": np.int64,
    "IntStorage": np.int32,
    "ShortStorage": np.int16,
    "CharStorage": np.int8,
    "ByteStorage": np.uint8,
    "BoolStorage": np.bool_,
}


class _Placeholder:
    """Stands in for any class the checkpoint names that is not a tensor or a container."""

    def __init__(self, *args, **kwargs):
        self.args = args

    def __setstate__(self, state):
        self.state = state


class _StorageType:
    def __init__(self, name: str):
        self.name = name


def _rebuild_tensor(storage, offset, size, stride, *_):
    """A numpy view of ``storage`` (flat array) with torch's offset/size/stride (in elements)."""
    if not size:
        return np.array(storage[offset])
    item = storage.itemsize
    return np.lib.stride_tricks.as_strided(
        storage[offset:], shape=tuple(size), strides=tuple(s * item for s in stride)
    ).copy()


def _rebuild_parameter(data, *_):
    return data


class _CheckpointUnpickler(pickle.Unpickler):
    def __init__(self, archive: zipfile.ZipFile, prefix: str, path: Path, file):
        super().__init__(file)
        self._archive, self._prefix, self._path = archive, prefix, path
        self._storages: dict[str, np.ndarray] = {}

    def find_class(self, module: str, name: str):
        if (module, name) == ("collections", "OrderedDict"):
            return collections.OrderedDict
        if module == "torch._utils" and name in ("_rebuild_tensor_v2", "_rebuild_tensor"):
            return _rebuild_tensor
        if module == "torch._utils" and name == "_rebuild_parameter":
            return _rebuild_parameter
        if module == "torch" and name in _STORAGE_DTYPES:
            return _StorageType(name)
        return _Placeholder

    def persistent_load(self, pid):
        kind, storage_type, key, _device, _numel = pid[:5]
        if kind != "storage" or not isinstance(storage_type, _StorageType):
            raise ModelFileError(self._path, f"unsupported tensor storage {pid[:2]!r}")
        if key not in self._storages:
            member = f"{self._prefix}data/{key}"
            try:
                data = self._archive.read(member)
            except KeyError:
                raise ModelFileError(self._path, f"tensor data {member!r} missing") from None
            dtype = _STORAGE_DTYPES[storage_type.name]
            if dtype == "bfloat16":  # the upper half of a float32
                bits = np.frombuffer(data, "<u2").astype(np.uint32) << 16
                array = bits.view(np.float32)
            else:
                array = np.frombuffer(data, np.dtype(dtype).newbyteorder("<"))
            self._storages[key] = array
        return self._storages[key]


def read_checkpoint(path: str | Path) -> object:
    """The object a ``torch.save`` zip checkpoint holds, with tensors as numpy arrays."""
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(path, "checkpoint file not found")
    if not zipfile.is_zipfile(path):
        raise ModelFileError(
            path,
            "not a PyTorch zip checkpoint (torch.save of PyTorch >= 1.6 writes a zip holding "
            "data.pkl); re-save a legacy checkpoint with a recent torch",
        )
    with zipfile.ZipFile(path) as archive:
        pickles = [n for n in archive.namelist() if n.endswith("data.pkl")]
        if not pickles:
            raise ModelFileError(path, "zip without data.pkl: not a PyTorch checkpoint")
        prefix = pickles[0][: -len("data.pkl")]
        has_byteorder = f"{prefix}byteorder" in archive.namelist()
        byteorder = archive.read(f"{prefix}byteorder") if has_byteorder else b"little"
        if byteorder.strip() != b"little":
            raise ModelFileError(path, f"big-endian checkpoint ({byteorder!r}) not supported")
        with archive.open(pickles[0]) as file:
            try:
                return _CheckpointUnpickler(archive, prefix, path, file).load()
            except (pickle.UnpicklingError, EOFError, ValueError, TypeError) as error:
                raise ModelFileError(path, f"unreadable data.pkl: {error}") from None


def read_state_dict(path: str | Path) -> dict[str, np.ndarray]:
    """The ``{name: array}`` weights of a checkpoint.

    Accepts a bare state_dict (zhulf0804's ``epoch_160.pth``) or a dict holding one under
    ``state_dict`` / ``model`` (mmdetection3d, training scripts); strips a ``module.`` prefix.
    """
    path = Path(path)
    content = read_checkpoint(path)
    if isinstance(content, dict):
        for key in ("state_dict", "model"):
            if isinstance(content.get(key), dict):
                content = content[key]
                break
    if not isinstance(content, dict) or not any(
        isinstance(v, np.ndarray) for v in content.values()
    ):
        raise ModelFileError(path, "checkpoint holds no state_dict of tensors")
    return {
        str(k).removeprefix("module."): v for k, v in content.items() if isinstance(v, np.ndarray)
    }
