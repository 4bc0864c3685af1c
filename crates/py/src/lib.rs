//! The `skillgraph._native` Python extension: the simulator ([`env::Env`], [`batch::BatchEnv`])
//! built from feature vectors ([`spec`]), and skill actors with the `/v1/act` blend
//! ([`actor`]). The typed Python package over it lives in `python/skillgraph`
//! (docs/python.md).

mod actor;
mod batch;
mod env;
mod spec;

use pyo3::prelude::*;

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<env::Env>()?;
    m.add_class::<batch::BatchEnv>()?;
    m.add_class::<actor::Actor>()?;
    m.add_function(wrap_pyfunction!(actor::blend, m)?)?;
    m.add_function(wrap_pyfunction!(spec::feature_names, m)?)?;
    m.add("ACT_DIM", skillgraph_sim::ACT_DIM)?;
    Ok(())
}
