"""Reading Trajectron++'s released ``model_registrar-100.pt`` without executing pickled code.

The file is torch's *legacy* (non-zip) serialization of a whole ``ModelRegistrar``: a pickle of
a ``torch.nn.ModuleDict`` whose keys name the parts (``PEDESTRIAN/node_history_encoder``, ...).
``torch.load(weights_only=True)`` refuses it (the legacy format records each module class, with
its source text, as a persistent id), and a plain ``torch.load`` would run whatever the pickle
names. Here a restricted unpickler reads it instead:

- ``find_class`` answers only the globals of that file (the module classes, ``OrderedDict``,
  ``_rebuild_tensor_v2`` / ``_rebuild_parameter``, ``FloatStorage``), each mapped to a plain
  holder that records what it was given; any other global is refused;
- persistent ids are ``('module', class, file, source)`` (the class, its source ignored) and
  ``('storage', FloatStorage, key, location, size, view)`` (a reference to raw data);
- layout: three small pickles (magic number, protocol version, system info), the object, a
  pickled list of storage keys, then per key an 8-byte little-endian element count and the raw
  little-endian float32 data; the file must end exactly there.

Result: :class:`Registrar`, the modules by name, each with its kind (``Linear``, ``LSTM``, ...),
its plain attributes and its parameters as float32 tensors.
"""
from __future__ import annotations

import io
import pickle
import struct
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from avgcn.models.base import ModelError

LEGACY_MAGIC = 0x1950A86A20F9469CFC6C  # torch.serialization.MAGIC_NUMBER
MODULE_CLASSES = {  # (module, name) of every nn.Module class the released files pickle -> its kind
    ("torch.nn.modules.container", "ModuleDict"): "ModuleDict",
    ("torch.nn.modules.container", "Sequential"): "Sequential",
    ("torch.nn.modules.linear", "Linear"): "Linear",
    ("torch.nn.modules.rnn", "LSTM"): "LSTM",
    ("torch.nn.modules.rnn", "GRUCell"): "GRUCell",
    ("model.components.additive_attention", "AdditiveAttention"): "AdditiveAttention",
}
PLAIN_ATTRIBUTES = (bool, int, float, str, type(None))


class _Module:
    """A pickled nn.Module, as data: ``kind`` and the ``__dict__`` the pickle BUILDs."""

    kind = "?"

    def __setstate__(self, state: dict) -> None:
        self.state = state


def _holder(kind: str) -> type:
    return type(f"Pickled{kind}", (_Module,), {"kind": kind})


HOLDERS = {key: _holder(kind) for key, kind in MODULE_CLASSES.items()}


class _FloatStorage:
    """Stands for ``torch.FloatStorage`` in persistent ids."""


@dataclass
class _StorageRef:
    key: str
    numel: int
    data: torch.Tensor | None = None  # (numel,) float32 once the raw part is read


@dataclass
class _TensorRef:
    storage: _StorageRef
    offset: int
    size: tuple[int, ...]
    stride: tuple[int, ...]

    def tensor(self) -> torch.Tensor:
        assert self.storage.data is not None
        return torch.as_strided(self.storage.data, self.size, self.stride, self.offset).clone()


def _rebuild_tensor_v2(storage, offset, size, stride, requires_grad=False, hooks=None, metadata=None):
    if not isinstance(storage, _StorageRef):
        raise pickle.UnpicklingError("a tensor whose storage is not a float storage")
    return _TensorRef(storage, int(offset), tuple(int(s) for s in size), tuple(int(s) for s in stride))


def _rebuild_parameter(data, requires_grad=True, hooks=None):
    if not isinstance(data, _TensorRef):
        raise pickle.UnpicklingError("a parameter that is not a tensor")
    return data


GLOBALS = {
    **HOLDERS,
    ("collections", "OrderedDict"): OrderedDict,
    ("torch._utils", "_rebuild_tensor_v2"): _rebuild_tensor_v2,
    ("torch._utils", "_rebuild_parameter"): _rebuild_parameter,
    ("torch", "FloatStorage"): _FloatStorage,
}


class _Refused(pickle.UnpicklingError):
    pass


class RestrictedUnpickler(pickle.Unpickler):
    """Answers only :data:`GLOBALS`; persistent ids are module classes or float storages."""

    def __init__(self, f, storages: dict[str, _StorageRef]):
        super().__init__(f, encoding="latin1")
        self.storages = storages

    def find_class(self, module: str, name: str):
        try:
            return GLOBALS[(module, name)]
        except KeyError:
            raise _Refused(f"refused to unpickle {module}.{name} (not in the Trajectron++ registrar's allow-list)") from None

    def persistent_load(self, pid):
        if isinstance(pid, tuple) and len(pid) == 4 and pid[0] == "module" and isinstance(pid[1], type) \
                and issubclass(pid[1], _Module):
            return pid[1]  # the class; its pickled source text is not used
        if isinstance(pid, tuple) and len(pid) == 6 and pid[0] == "storage":
            _, kind, key, _location, numel, view = pid
            if kind is not _FloatStorage:
                raise _Refused(f"refused storage type {getattr(kind, '__name__', kind)!r} (only float32 storages)")
            if view is not None:
                raise _Refused("refused a storage view (the released files have none)")
            if not isinstance(key, str) or not isinstance(numel, int) or numel < 0:
                raise _Refused("malformed storage id")
            return self.storages.setdefault(key, _StorageRef(key, numel))
        raise _Refused(f"refused persistent id {str(pid)[:40]!r}")


@dataclass
class Module:
    """One registrar entry: its kind, plain attributes and parameters (name -> float32 tensor)."""

    kind: str
    attributes: dict[str, object] = field(default_factory=dict)
    parameters: dict[str, torch.Tensor] = field(default_factory=dict)


@dataclass
class Registrar:
    """The released ModelRegistrar: modules by name (``PEDESTRIAN/decoder/rnn_cell``, ...)."""

    modules: dict[str, Module]
    storages: int  # number of raw storages in the file
    floats: int  # float32 values in them

    def state_dict(self) -> dict[str, torch.Tensor]:
        """``NAME.PARAM`` -> tensor over every module (Sequential children as ``NAME.0.PARAM``)."""
        return {f"{name}.{p}": t for name, m in self.modules.items() for p, t in m.parameters.items()}


def _parameters(holder: _Module, prefix: str = "") -> dict[str, torch.Tensor]:
    """``holder``'s parameters and its children's, named as in a state dict (``w1.weight``, ``0.bias``)."""
    state = holder.state
    params = {prefix + k: v.tensor() for k, v in state.get("_parameters", {}).items() if v is not None}
    for child_name, child in state.get("_modules", {}).items():
        if not isinstance(child, _Module):
            raise pickle.UnpicklingError(f"{prefix}{child_name} is not a module")
        params.update(_parameters(child, f"{prefix}{child_name}."))
    return params


def _module(holder: _Module) -> Module:
    attrs = {k: v for k, v in holder.state.items() if not k.startswith("_") and isinstance(v, PLAIN_ATTRIBUTES)}
    for child_name, child in holder.state.get("_modules", {}).items():
        attrs[f"{child_name}.kind"] = child.kind
    return Module(holder.kind, attrs, _parameters(holder))


def _read_storages(f: io.BufferedIOBase, keys: list[str], storages: dict[str, _StorageRef], path: Path) -> int:
    floats = 0
    for key in keys:
        ref = storages.get(key)
        if ref is None:
            raise ModelError(f"{path}: storage {key!r} is listed but no tensor uses it")
        head = f.read(8)
        if len(head) != 8:
            raise ModelError(f"{path}: truncated (storage {key!r} has no size)")
        (count,) = struct.unpack("<q", head)
        if count != ref.numel:
            raise ModelError(f"{path}: storage {key!r} holds {count} values, its tensors expect {ref.numel}")
        raw = f.read(4 * count)
        if len(raw) != 4 * count:
            raise ModelError(f"{path}: truncated inside storage {key!r}")
        ref.data = torch.from_numpy(np.frombuffer(raw, dtype="<f4").astype(np.float32))
        floats += count
    return floats


def read_registrar(path: str | Path) -> Registrar:
    """The registrar in ``path``, read without executing pickled code; any problem is one ModelError line."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"{path}: Trajectron++ weights file not found")
    storages: dict[str, _StorageRef] = {}
    with open(path, "rb") as f:
        try:
            magic = RestrictedUnpickler(f, storages).load()
            if magic != LEGACY_MAGIC:
                raise ModelError(f"{path}: not a legacy torch file (a zip-format torch file or another pickle); "
                                 "expected Trajectron++'s model_registrar-100.pt")
            RestrictedUnpickler(f, storages).load()  # protocol version
            RestrictedUnpickler(f, storages).load()  # system info (byte order, type sizes)
            root = RestrictedUnpickler(f, storages).load()
            keys = RestrictedUnpickler(f, storages).load()
        except ModelError:
            raise
        except _Refused as e:
            raise ModelError(f"{path}: {e}") from None
        except Exception as e:  # noqa: BLE001 - a corrupt or foreign pickle raises many types
            raise ModelError(f"{path}: not a readable Trajectron++ registrar ({type(e).__name__}: "
                             f"{' '.join(str(e).split())[:120]})") from None
        if not isinstance(keys, list) or not all(isinstance(k, str) for k in keys):
            raise ModelError(f"{path}: malformed storage key list")
        floats = _read_storages(f, keys, storages, path)
        if f.read(1):
            raise ModelError(f"{path}: bytes after the last storage (not a Trajectron++ registrar as released)")
    if not isinstance(root, _Module) or root.kind != "ModuleDict":
        raise ModelError(f"{path}: not a Trajectron++ registrar (the object is not a ModuleDict)")
    if set(storages) != set(keys):
        raise ModelError(f"{path}: tensors use storages the file does not hold")
    modules: dict[str, Module] = {}
    try:
        for name, holder in root.state.get("_modules", {}).items():
            if not isinstance(holder, _Module):
                raise pickle.UnpicklingError(f"{name} is not a module")
            modules[name] = _module(holder)
    except pickle.UnpicklingError as e:
        raise ModelError(f"{path}: {e}") from None
    return Registrar(modules, len(keys), floats)
