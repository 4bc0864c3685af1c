//! A skill file's deterministic actor for Python: its layers (for the numpy, torch and ONNX
//! forms built in `python/skillgraph/skills.py`), its metadata, and the Rust forward pass and
//! blend `a = Σ w_j μ_j(o)` that `/v1/act` serves.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use skillgraph_marl::mlp::LEAKY_SLOPE;
use skillgraph_marl::policy::{self, BlendRule, Policy};
use skillgraph_marl::skill::{Skill, ACTIVATION};

type Layer<'py> = (Bound<'py, PyArray2<f32>>, Bound<'py, PyArray1<f32>>);

/// The actor μ of a skill: observations (rows × obs_dim) → actions (rows × act_dim) in [−1, 1].
#[pyclass(module = "skillgraph._native", frozen)]
pub struct Actor {
    policy: Policy,
    meta: String,
}

fn value_error(err: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(err.to_string())
}

fn observations<'a>(obs: &'a PyReadonlyArray2<'_, f32>, obs_dim: usize) -> PyResult<&'a [f32]> {
    if obs.shape()[1] != obs_dim {
        return Err(PyValueError::new_err(format!(
            "observations: expected {obs_dim} values per row (the skill's observation size), got {}",
            obs.shape()[1]
        )));
    }
    obs.as_slice()
        .map_err(|_| PyValueError::new_err("observations: must be a C-contiguous float32 array"))
}

#[pymethods]
impl Actor {
    /// The actor of a skill file's bytes (critic and trainer state are ignored).
    #[staticmethod]
    fn from_bytes(bytes: &[u8]) -> PyResult<Self> {
        let skill = Skill::from_bytes(bytes).map_err(value_error)?;
        let meta = serde_json::to_string(&skill.meta).map_err(value_error)?;
        let policy = Policy::new(skill.actor).map_err(value_error)?;
        Ok(Self { policy, meta })
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.policy.obs_dim()
    }

    #[getter]
    fn act_dim(&self) -> usize {
        self.policy.act_dim()
    }

    /// The skill's metadata (family, env, task, training) as JSON.
    #[getter]
    fn meta(&self) -> &str {
        &self.meta
    }

    /// The hidden layers' activation (`leaky_relu`); the output is tanh.
    #[getter]
    fn hidden_activation(&self) -> &'static str {
        ACTIVATION
    }

    #[getter]
    fn leaky_slope(&self) -> f32 {
        LEAKY_SLOPE
    }

    /// `(weight out × in, bias)` per linear layer, first to last (PyTorch's `nn.Linear` layout).
    fn layers<'py>(&self, py: Python<'py>) -> Vec<Layer<'py>> {
        self.policy
            .actor()
            .layers()
            .iter()
            .map(|l| {
                let w = Array2::from_shape_vec((l.out_dim(), l.in_dim()), l.weight().to_vec())
                    .expect("out × in weights");
                (w.into_pyarray(py), PyArray1::from_slice(py, l.bias()))
            })
            .collect()
    }

    /// The Rust forward pass on `obs` (rows × obs_dim, float32).
    fn act<'py>(
        &self,
        py: Python<'py>,
        obs: PyReadonlyArray2<'py, f32>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let rows = obs.shape()[0];
        let flat = observations(&obs, self.policy.obs_dim())?;
        let out = py.detach(|| self.policy.act(flat)).map_err(value_error)?;
        let out =
            Array2::from_shape_vec((rows, self.policy.act_dim()), out).expect("rows × act_dim");
        Ok(out.into_pyarray(py))
    }
}

/// The blended action `Σ w_j μ_j(o)` of `members` (`(actor, weight)` pairs) on `obs`, in f64,
/// as `/v1/act` computes it; `rule` `sum` (the service's) or `norm` (rescaled to the members'
/// mean action norm).
#[pyfunction]
#[pyo3(signature = (members, obs, rule="sum"))]
pub fn blend<'py>(
    py: Python<'py>,
    members: Vec<(PyRef<'py, Actor>, f64)>,
    obs: PyReadonlyArray2<'py, f32>,
    rule: &str,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let rule = match rule {
        "sum" => BlendRule::Sum,
        "norm" => BlendRule::NormPreserving,
        other => {
            return Err(PyValueError::new_err(format!(
                "rule: expected `sum` or `norm`, got `{other}`"
            )))
        }
    };
    let first = members
        .first()
        .ok_or_else(|| PyValueError::new_err("members: a blend needs at least one skill"))?;
    let (obs_dim, act_dim) = (first.0.policy.obs_dim(), first.0.policy.act_dim());
    let rows = obs.shape()[0];
    let flat = observations(&obs, obs_dim)?;
    let weighted: Vec<(&Policy, f64)> = members.iter().map(|(a, w)| (&a.policy, *w)).collect();
    let out = py
        .detach(|| policy::blend_with(&weighted, flat, rule))
        .map_err(value_error)?;
    let out = Array2::from_shape_vec((rows, act_dim), out).expect("rows × act_dim");
    Ok(out.into_pyarray(py))
}
