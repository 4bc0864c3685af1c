"""Skills in Python: a skill file's deterministic actor μ as numpy (:func:`load`), as a PyTorch
``nn.Module`` (:meth:`Skill.to_torch`, when torch is installed) and as an ONNX model
(:func:`export_onnx`, built with the ``onnx`` package, no torch needed), and the blend
``a = Σ w_j μ_j(o)`` with the checks and arithmetic of the service's ``POST /v1/act``.

The actor is ``Linear → LeakyReLU(0.01)`` per hidden layer, then ``Linear → tanh`` (PyTorch's
``nn.Linear`` layout: ``weight`` is ``out × in``)."""

from __future__ import annotations

import json
import os
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Union

import numpy as np
import numpy.typing as npt

from . import _native

#: ONNX opset of the exported actors (Gemm, LeakyRelu and Tanh are unchanged since opset 13).
ONNX_OPSET = 17
#: IR version of the exported models: read by onnxruntime 1.10 and later.
ONNX_IR_VERSION = 8
#: Most skills one blend may hold, and the tolerance on its weights summing to 1 (``/v1/act``).
MAX_MEMBERS = 16
WEIGHT_SUM_TOLERANCE = 1e-6

PathLike = Union[str, "os.PathLike[str]"]


@dataclass(frozen=True)
class Layer:
    weight: npt.NDArray[np.float32]
    """``out × in``."""
    bias: npt.NDArray[np.float32]


class Skill:
    """A skill's actor μ: ``act(obs)`` maps ``(rows, obs_dim)`` observations to ``(rows,
    act_dim)`` actions in [−1, 1] with numpy alone."""

    def __init__(self, native: _native.Actor, name: str = "") -> None:
        self.native = native
        self.name = name
        self.obs_dim = native.obs_dim
        self.act_dim = native.act_dim
        self.leaky_slope = float(np.float32(native.leaky_slope))
        self.layers = [Layer(np.asarray(w), np.asarray(b)) for w, b in native.layers()]
        #: What the skill was trained for: ``family``, ``env``, ``task``, ``training``.
        self.meta: dict[str, Any] = json.loads(native.meta)

    @classmethod
    def from_bytes(cls, data: bytes, name: str = "") -> "Skill":
        return cls(_native.Actor.from_bytes(data), name)

    def _observations(self, obs: npt.ArrayLike) -> npt.NDArray[np.float32]:
        x = np.asarray(obs, dtype=np.float32)
        if x.ndim == 1:
            x = x[None, :]
        if x.ndim != 2 or x.shape[1] != self.obs_dim:
            raise ValueError(
                f"observations: expected rows of {self.obs_dim} values (the skill's observation "
                f"size), got shape {x.shape}"
            )
        return x

    def act(self, obs: npt.ArrayLike) -> npt.NDArray[np.float32]:
        """μ(obs) in float32 with numpy."""
        x = self._observations(obs)
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            x = x @ layer.weight.T + layer.bias
            if i < last:
                x = np.where(x > 0, x, x * np.float32(self.leaky_slope)).astype(np.float32)
        return np.tanh(x).astype(np.float32)

    def act_native(self, obs: npt.ArrayLike) -> npt.NDArray[np.float32]:
        """μ(obs) by the Rust actor (the service's arithmetic)."""
        return self.native.act(np.ascontiguousarray(self._observations(obs)))

    def to_torch(self) -> Any:
        """The actor as a ``torch.nn.Sequential`` (float32) with the same outputs."""
        try:
            import torch
            from torch import nn
        except ImportError as err:
            raise ImportError("Skill.to_torch needs PyTorch: pip install torch") from err
        modules: list[Any] = []
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            out_dim, in_dim = layer.weight.shape
            linear = nn.Linear(in_dim, out_dim)
            with torch.no_grad():
                linear.weight.copy_(torch.from_numpy(layer.weight.copy()))
                linear.bias.copy_(torch.from_numpy(layer.bias.copy()))
            modules.append(linear)
            modules.append(nn.LeakyReLU(self.leaky_slope) if i < last else nn.Tanh())
        return nn.Sequential(*modules).eval()

    def to_onnx(self) -> Any:
        """The actor as an ``onnx.ModelProto``: input ``obs`` ``(rows, obs_dim)`` float32, output
        ``actions`` ``(rows, act_dim)``; opset :data:`ONNX_OPSET`."""
        try:
            import onnx
            from onnx import TensorProto, helper, numpy_helper
        except ImportError as err:
            raise ImportError("ONNX export needs the onnx package: pip install onnx") from err
        nodes, inits = [], []
        x = "obs"
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            w, b, y = f"fc{i + 1}.weight", f"fc{i + 1}.bias", f"fc{i + 1}"
            inits += [numpy_helper.from_array(layer.weight, w), numpy_helper.from_array(layer.bias, b)]
            nodes.append(helper.make_node("Gemm", [x, w, b], [y], transB=1))
            out = f"act{i + 1}" if i < last else "actions"
            if i < last:
                nodes.append(helper.make_node("LeakyRelu", [y], [out], alpha=self.leaky_slope))
            else:
                nodes.append(helper.make_node("Tanh", [y], [out]))
            x = out
        graph = helper.make_graph(
            nodes,
            self.name or "actor",
            [helper.make_tensor_value_info("obs", TensorProto.FLOAT, ["rows", self.obs_dim])],
            [helper.make_tensor_value_info("actions", TensorProto.FLOAT, ["rows", self.act_dim])],
            inits,
        )
        model = helper.make_model(
            graph,
            producer_name="skillgraph",
            opset_imports=[helper.make_opsetid("", ONNX_OPSET)],
            ir_version=ONNX_IR_VERSION,
        )
        model.doc_string = json.dumps({"skill": self.name, **self.meta})
        onnx.checker.check_model(model)
        return model


def load(path: PathLike) -> Skill:
    """The actor of a skill file (``*.safetensors``, as shipped under ``skills/`` or served by
    ``GET /v1/skills/{name}/weights``)."""
    with open(path, "rb") as f:
        data = f.read()
    name = os.path.basename(os.fspath(path)).removesuffix(".safetensors")
    try:
        return Skill.from_bytes(data, name)
    except ValueError as err:
        raise ValueError(f"{os.fspath(path)}: {err}") from None


def export_onnx(skill: Union[Skill, PathLike], out: PathLike) -> None:
    """Writes ``skill`` (a :class:`Skill` or a skill file) as an ONNX model to ``out``."""
    import onnx

    if not isinstance(skill, Skill):
        skill = load(skill)
    onnx.save(skill.to_onnx(), os.fspath(out))


def blend(
    members: Sequence[tuple[Skill, float]], observations: npt.ArrayLike
) -> npt.NDArray[np.float64]:
    """``Σ w_j μ_j(o)`` for every observation row, in float64, as ``POST /v1/act`` answers: 1 to
    :data:`MAX_MEMBERS` distinct skills of the same dims, weights in (0, 1] summing to 1, finite
    observations; errors are ``ValueError``s naming the field (``skills[1].weight``, …)."""
    if not 1 <= len(members) <= MAX_MEMBERS:
        raise ValueError(f"skills: name 1 to {MAX_MEMBERS} skills, got {len(members)}")
    for i, (skill, weight) in enumerate(members):
        if not (np.isfinite(weight) and 0.0 < weight <= 1.0):
            raise ValueError(f"skills[{i}].weight: must be a number in (0, 1]")
        if any(other is skill or (skill.name and other.name == skill.name) for other, _ in members[:i]):
            raise ValueError(f"skills[{i}].skill: `{skill.name}` is named twice")
    total = sum(float(w) for _, w in members)
    if abs(total - 1.0) > WEIGHT_SUM_TOLERANCE:
        raise ValueError(f"skills: the weights must sum to 1, they sum to {total}")
    first = members[0][0]
    for i, (skill, _) in enumerate(members):
        if (skill.obs_dim, skill.act_dim) != (first.obs_dim, first.act_dim):
            raise ValueError(
                f"skills[{i}].skill: `{skill.name}` maps {skill.obs_dim} observations to "
                f"{skill.act_dim} actions, `{first.name}` maps {first.obs_dim} to "
                f"{first.act_dim}: they cannot be blended"
            )
    obs = first._observations(observations)
    bad = np.argwhere(~np.isfinite(obs))
    if len(bad):
        i, j = bad[0]
        raise ValueError(f"observations[{i}][{j}]: must be a finite number within the f32 range")
    out = np.zeros((obs.shape[0], first.act_dim), np.float64)
    for skill, weight in members:
        out += float(weight) * skill.act(obs).astype(np.float64)
    return out
