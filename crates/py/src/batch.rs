//! Many simulators stepped together for Python: [`skillgraph_sim::BatchEnv`] with the GIL
//! released, the learning team's rows in and out as `(n_envs, n_agents, …)` numpy arrays, and
//! finished episodes restarted in place with the next seed.

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray3, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use skillgraph_sim::ACT_DIM;

use crate::spec::{self, EnvValue};

type Step<'py> = (
    Bound<'py, PyArray3<f32>>,
    Bound<'py, PyArray2<f32>>,
    Bound<'py, PyArray1<bool>>,
    Bound<'py, PyArray2<bool>>,
);

/// `n_envs` simulators; agent `a` is row `n_leaders + a` (the learning team, leaders left out).
#[pyclass(module = "skillgraph._native")]
pub struct BatchEnv {
    inner: skillgraph_sim::BatchEnv,
    first: usize,
    agents: usize,
    /// Every row's actions (scripted rows stay 0: the simulator does not read them).
    actions: Vec<f32>,
    next_seed: u64,
    auto_reset: bool,
}

impl BatchEnv {
    fn obs(&self) -> Vec<f32> {
        let d = self.inner.env(0).obs_dim();
        let mut out = Vec::with_capacity(self.inner.len() * self.agents * d);
        for env in self.inner.envs() {
            out.extend_from_slice(&env.obs()[self.first * d..(self.first + self.agents) * d]);
        }
        out
    }

    fn obs_array<'py>(&self, py: Python<'py>, flat: Vec<f32>) -> Bound<'py, PyArray3<f32>> {
        let shape = (self.inner.len(), self.agents, self.inner.env(0).obs_dim());
        Array3::from_shape_vec(shape, flat)
            .expect("one obs row per env and agent")
            .into_pyarray(py)
    }
}

#[pymethods]
impl BatchEnv {
    #[new]
    #[pyo3(signature = (n_envs, family, environment, task, n_agents=None, max_steps=None, red=None, auto_reset=true, observe_health=false))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        n_envs: usize,
        family: &str,
        environment: Vec<EnvValue>,
        task: Vec<f64>,
        n_agents: Option<usize>,
        max_steps: Option<u32>,
        red: Option<&str>,
        auto_reset: bool,
        observe_health: bool,
    ) -> PyResult<Self> {
        if n_envs == 0 {
            return Err(PyValueError::new_err("n_envs: must be at least 1"));
        }
        let cfg = spec::config(
            family,
            environment,
            task,
            n_agents,
            max_steps,
            red,
            observe_health,
        )?;
        let inner = skillgraph_sim::BatchEnv::new(cfg, n_envs).map_err(spec::value_error)?;
        let env = inner.env(0);
        let first = env.n_leaders();
        let agents = env.n_green() - first;
        let actions = vec![0.0; n_envs * env.n_agents() * ACT_DIM];
        Ok(Self {
            inner,
            first,
            agents,
            actions,
            next_seed: 0,
            auto_reset,
        })
    }

    #[getter]
    fn n_envs(&self) -> usize {
        self.inner.len()
    }

    /// Learning agents per env.
    #[getter]
    fn n_agents(&self) -> usize {
        self.agents
    }

    #[getter]
    fn obs_dim(&self) -> usize {
        self.inner.env(0).obs_dim()
    }

    /// Env `k` starts from `seed + k` (as a Rust `Env::reset(seed + k)`); later restarts take
    /// the seeds after those. Returns the observations, `(n_envs, n_agents, obs_dim)`.
    fn reset<'py>(&mut self, py: Python<'py>, seed: u64) -> Bound<'py, PyArray3<f32>> {
        let n = self.inner.len() as u64;
        let seeds: Vec<u64> = (0..n).map(|k| seed.wrapping_add(k)).collect();
        let flat = py.detach(|| {
            self.inner.reset(&seeds);
            self.obs()
        });
        self.next_seed = seed.wrapping_add(n);
        self.obs_array(py, flat)
    }

    /// One step of every env with `actions` `(n_envs, n_agents, 2)`. Returns `(obs, rewards,
    /// done, alive)`: `(n_envs, n_agents, obs_dim)`, `(n_envs, n_agents)`, `(n_envs,)`,
    /// `(n_envs, n_agents)`. With `auto_reset`, an env whose episode ended is restarted and
    /// `obs` is its new episode's first observation (`done` and `rewards` are the ended step's).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: PyReadonlyArray3<'py, f32>,
    ) -> PyResult<Step<'py>> {
        let (e, a) = (self.inner.len(), self.agents);
        if actions.shape() != [e, a, ACT_DIM] {
            return Err(PyValueError::new_err(format!(
                "actions: expected shape ({e}, {a}, {ACT_DIM}), got {:?}",
                actions.shape()
            )));
        }
        let given = actions.as_array();
        let rows = self.inner.env(0).n_agents();
        for (k, block) in self.actions.chunks_exact_mut(rows * ACT_DIM).enumerate() {
            let learners = &mut block[self.first * ACT_DIM..(self.first + a) * ACT_DIM];
            for (i, pair) in learners.chunks_exact_mut(ACT_DIM).enumerate() {
                pair[0] = given[[k, i, 0]];
                pair[1] = given[[k, i, 1]];
            }
        }
        let (first, auto_reset) = (self.first, self.auto_reset);
        let (flat, rewards, done, alive) = py.detach(|| {
            self.inner.step(&self.actions);
            let mut rewards = Vec::with_capacity(e * a);
            let mut alive = Vec::with_capacity(e * a);
            let mut done = Vec::with_capacity(e);
            for env in self.inner.envs() {
                rewards.extend_from_slice(&env.rewards()[first..first + a]);
                alive.extend_from_slice(&env.alive()[first..first + a]);
                done.push(env.done());
            }
            if auto_reset {
                for (k, finished) in done.iter().enumerate() {
                    if *finished {
                        self.inner.reset_one(k, self.next_seed);
                        self.next_seed = self.next_seed.wrapping_add(1);
                    }
                }
            }
            (self.obs(), rewards, done, alive)
        });
        let rewards = Array2::from_shape_vec((e, a), rewards).expect("e × a rewards");
        let alive = Array2::from_shape_vec((e, a), alive).expect("e × a flags");
        Ok((
            self.obs_array(py, flat),
            rewards.into_pyarray(py),
            Array1::from_vec(done).into_pyarray(py),
            alive.into_pyarray(py),
        ))
    }
}
