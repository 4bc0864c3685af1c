//! One simulator instance for Python: the flat buffers of [`skillgraph_sim::Env`] as numpy
//! arrays (every row; the Python side picks the learning team's), its step info as a dict, and
//! frames as RGB arrays.

use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArrayDyn};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use skillgraph_sim::render::{self, Frame};
use skillgraph_sim::{StepInfo, TeamInfo};

use crate::spec::{self, EnvValue};

/// A simulator; rows are flocking `0..N` (leaders first) or adversarial green then red.
#[pyclass(module = "skillgraph._native")]
pub struct Env {
    inner: skillgraph_sim::Env,
}

/// The step info as a dict (`outcome` is `None` until an adversarial episode ends).
pub fn info_dict<'py>(py: Python<'py>, info: &StepInfo) -> PyResult<Bound<'py, PyDict>> {
    let team = |t: &TeamInfo| -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        d.set_item("alive", t.alive)?;
        d.set_item("deaths", t.deaths)?;
        d.set_item("kills", t.kills)?;
        d.set_item("attacks", t.attacks)?;
        d.set_item("damage_taken", t.damage_taken)?;
        d.set_item("mean_reward", t.mean_reward)?;
        d.set_item("order", t.order)?;
        d.set_item("distance_error", t.distance_error)?;
        d.set_item("distance_metric", t.distance_metric)?;
        Ok(d)
    };
    let d = PyDict::new(py);
    d.set_item("step", info.step)?;
    d.set_item("time", info.time)?;
    d.set_item("done", info.done)?;
    let outcome = info.outcome.map(|o| match o {
        skillgraph_sim::Outcome::GreenWins => "green_wins",
        skillgraph_sim::Outcome::RedWins => "red_wins",
        skillgraph_sim::Outcome::BothEliminated => "both_eliminated",
        skillgraph_sim::Outcome::Timeout => "timeout",
    });
    d.set_item("outcome", outcome)?;
    d.set_item("green", team(&info.green)?)?;
    d.set_item("red", team(&info.red)?)?;
    Ok(d)
}

#[pymethods]
impl Env {
    #[new]
    #[pyo3(signature = (family, environment, task, n_agents=None, max_steps=None, red=None, observe_health=false))]
    fn new(
        family: &str,
        environment: Vec<EnvValue>,
        task: Vec<f64>,
        n_agents: Option<usize>,
        max_steps: Option<u32>,
        red: Option<&str>,
        observe_health: bool,
    ) -> PyResult<Self> {
        let cfg = spec::config(
            family,
            environment,
            task,
            n_agents,
            max_steps,
            red,
            observe_health,
        )?;
        let inner = skillgraph_sim::Env::new(cfg).map_err(spec::value_error)?;
        Ok(Self { inner })
    }

    /// Starts an episode drawn with `seed`, as the Rust `Env::reset`.
    fn reset(&mut self, seed: u64) {
        self.inner.reset(seed);
    }

    /// One step; `actions` holds 2 values per row (any shape with that many, C order).
    fn step(&mut self, py: Python<'_>, actions: PyReadonlyArrayDyn<'_, f32>) -> PyResult<()> {
        let actions = actions
            .as_slice()
            .map_err(|_| PyValueError::new_err("actions: must be a C-contiguous float32 array"))?;
        let want = self.inner.n_agents() * self.inner.act_dim();
        if actions.len() != want {
            return Err(PyValueError::new_err(format!(
                "actions: expected {want} values (rows × 2), got {}",
                actions.len()
            )));
        }
        let inner = &mut self.inner;
        py.detach(|| {
            inner.step(actions);
        });
        Ok(())
    }

    #[getter]
    fn n_rows(&self) -> usize {
        self.inner.n_agents()
    }

    #[getter]
    fn n_green(&self) -> usize {
        self.inner.n_green()
    }

    #[getter]
    fn n_leaders(&self) -> usize {
        self.inner.n_leaders()
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.inner.obs_dim()
    }

    #[getter]
    fn act_dim(&self) -> usize {
        self.inner.act_dim()
    }

    #[getter]
    fn episode_len(&self) -> u32 {
        self.inner.config().episode_len
    }

    #[getter]
    fn family(&self) -> &'static str {
        self.inner.config().family().name()
    }

    #[getter]
    fn done(&self) -> bool {
        self.inner.done()
    }

    /// Observations, rows × obs_dim (dead rows 0).
    fn obs<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f32>> {
        rows(self.inner.obs(), self.inner.obs_dim()).into_pyarray(py)
    }

    fn rewards<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f32>> {
        PyArray1::from_slice(py, self.inner.rewards())
    }

    fn alive<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_slice(py, self.inner.alive())
    }

    /// Rows that act next: learning team, alive, not a leader.
    fn learner_mask<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<bool>> {
        PyArray1::from_slice(py, self.inner.learner_mask())
    }

    /// Positions, rows × 2, m.
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let flat: Vec<f64> = self
            .inner
            .positions()
            .iter()
            .flat_map(|p| [p.x, p.y])
            .collect();
        rows(&flat, 2).into_pyarray(py)
    }

    /// Velocities, rows × 2, m/s.
    fn velocities<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray2<f64>> {
        let flat: Vec<f64> = self
            .inner
            .velocities()
            .iter()
            .flat_map(|v| [v.x, v.y])
            .collect();
        rows(&flat, 2).into_pyarray(py)
    }

    fn info<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        info_dict(py, self.inner.info())
    }

    /// The current state drawn as `docs/simulator.md`'s snapshots: height × width × 3 bytes.
    fn render<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray3<u8>>> {
        let frame = Frame::capture(&self.inner);
        let pixels = py
            .detach(|| render::rgb(&frame))
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        let (w, h) = render::SIZE;
        let image = Array3::from_shape_vec((h as usize, w as usize, 3), pixels)
            .expect("render::rgb fills SIZE.1 × SIZE.0 × 3 bytes");
        Ok(image.into_pyarray(py))
    }
}

/// A row-major copy of `flat` with `width` columns.
fn rows<T: Copy>(flat: &[T], width: usize) -> Array2<T> {
    Array2::from_shape_vec((flat.len() / width.max(1), width), flat.to_vec())
        .expect("the buffer holds whole rows")
}
