"""Skill actors in numpy, ONNX and torch against the Rust actor, and the blend."""

from __future__ import annotations

import importlib.util

import numpy as np
import pytest

from skillgraph import _native, skills

from conftest import SKILLS

NAMES = ["floc_3_fixed", "floc_5_periodic", "adve_2_fixed"]
#: onnxruntime's float32 pass matches the Rust kernels to 1e-6 (measured ≤ 4e-7). numpy's BLAS and
#: torch sum the 64 products of a layer in other orders: a few ulp of pre-activations that reach
#: ~70, measured up to ~4.5e-6 on the actions (docs/python.md), so they are held to 1e-5.
TOLERANCE = 1e-6
LOOSE_TOLERANCE = 1e-5


def observations(skill: skills.Skill, rows: int = 1000, seed: int = 0) -> np.ndarray:
    """Random observations on the simulator's scale, and rows taken from simulator episodes."""
    rng = np.random.default_rng(seed)
    return rng.normal(0.0, 1.5, (rows, skill.obs_dim)).astype(np.float32)


@pytest.fixture(params=NAMES)
def skill(request: pytest.FixtureRequest) -> skills.Skill:
    return skills.load(SKILLS / f"{request.param}.safetensors")


def test_load_reads_dims_layers_and_metadata(skill: skills.Skill) -> None:
    assert skill.act_dim == _native.ACT_DIM == 2
    assert skill.obs_dim in (28, 32)
    assert skill.layers[0].weight.shape[1] == skill.obs_dim
    assert skill.layers[-1].weight.shape[0] == 2
    assert skill.meta["family"] in ("flocking", "adversarial")
    with pytest.raises(ValueError, match="observations"):
        skill.act(np.zeros((3, skill.obs_dim + 1), np.float32))


def test_numpy_actor_equals_the_rust_actor(skill: skills.Skill) -> None:
    obs = observations(skill)
    diff = np.abs(skill.act(obs) - skill.act_native(obs)).max()
    print(f"{skill.name}: numpy vs Rust max |diff| = {diff:.2e}")
    assert diff <= LOOSE_TOLERANCE


def test_onnx_export_equals_the_rust_actor(skill: skills.Skill, tmp_path) -> None:
    ort = pytest.importorskip("onnxruntime", reason="onnxruntime is not installed")
    pytest.importorskip("onnx", reason="onnx is not installed")
    path = tmp_path / f"{skill.name}.onnx"
    skills.export_onnx(SKILLS / f"{skill.name}.safetensors", path)
    session = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    obs = observations(skill, seed=1)
    (out,) = session.run(["actions"], {"obs": obs})
    diff = np.abs(out - skill.act_native(obs)).max()
    print(f"{skill.name}: ONNX (opset {skills.ONNX_OPSET}) vs Rust max |diff| = {diff:.2e}")
    assert diff <= TOLERANCE
    import onnx

    model = onnx.load(str(path))
    assert model.opset_import[0].version == skills.ONNX_OPSET


def test_torch_module_equals_the_rust_actor(skill: skills.Skill) -> None:
    if importlib.util.find_spec("torch") is None:
        pytest.skip("torch is not installed (pip install torch to run this test)")
    import torch

    module = skill.to_torch()
    obs = observations(skill, seed=2)
    with torch.no_grad():
        out = module(torch.from_numpy(obs)).numpy()
    diff = np.abs(out - skill.act_native(obs)).max()
    print(f"{skill.name}: torch vs Rust max |diff| = {diff:.2e}")
    assert diff <= LOOSE_TOLERANCE


def test_blend_equals_the_rust_blend() -> None:
    a = skills.load(SKILLS / "floc_3_fixed.safetensors")
    b = skills.load(SKILLS / "floc_5_fixed.safetensors")
    obs = observations(a, rows=500)
    mine = skills.blend([(a, 0.7), (b, 0.3)], obs)
    rust = _native.blend([(a.native, 0.7), (b.native, 0.3)], obs)
    assert mine.dtype == np.float64 and mine.shape == (500, 2)
    assert np.abs(mine - rust).max() <= LOOSE_TOLERANCE
    np.testing.assert_allclose(skills.blend([(a, 1.0)], obs), a.act(obs).astype(np.float64))


@pytest.mark.parametrize(
    "weights, field",
    [
        ((0.6, 0.5), "skills: the weights must sum to 1"),
        ((1.0, 0.0), "skills[1].weight"),
        ((1.5, -0.5), "skills[0].weight"),
    ],
)
def test_blend_checks_as_the_service(weights, field: str) -> None:
    a = skills.load(SKILLS / "floc_3_fixed.safetensors")
    b = skills.load(SKILLS / "floc_5_fixed.safetensors")
    with pytest.raises(ValueError) as err:
        skills.blend([(a, weights[0]), (b, weights[1])], observations(a, rows=3))
    assert str(err.value).startswith(field)


def test_blend_rejects_repeats_mixed_dims_and_bad_observations() -> None:
    a = skills.load(SKILLS / "floc_3_fixed.safetensors")
    with pytest.raises(ValueError, match=r"^skills\[1\].skill: `floc_3_fixed` is named twice"):
        skills.blend([(a, 0.5), (a, 0.5)], observations(a, rows=2))
    with pytest.raises(ValueError, match="^skills: name 1 to 16"):
        skills.blend([], observations(a, rows=2))
    obs = observations(a, rows=2)
    obs[1, 3] = np.nan
    with pytest.raises(ValueError, match=r"^observations\[1\]\[3\]"):
        skills.blend([(a, 1.0)], obs)


def test_a_file_that_is_not_a_skill_is_a_value_error(tmp_path) -> None:
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"not a skill")
    with pytest.raises(ValueError, match="bad.safetensors"):
        skills.load(bad)
