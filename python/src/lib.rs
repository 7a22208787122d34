//! `leadpredict._core`: the Rust core for Python. Roads and truck presets ([`road`]), every
//! predictor by name ([`predictor`]), the predictor + MPC follower ([`follower`]) and the
//! commands returning what their JSON/CSV files hold ([`commands`]); `leadpredict-sumo`'s
//! scenarios and trucks for TraCI scripts ([`sumo`]). Errors become
//! `leadpredict.LeadpredictError` with the CLI's message.

mod commands;
mod convert;
mod follower;
mod predictor;
mod road;
#[cfg(feature = "sumo")]
mod sumo;

use pyo3::prelude::*;

pyo3::create_exception!(
    _core,
    LeadpredictError,
    pyo3::exceptions::PyValueError,
    "Bad input or a failed run; the message is the one the leadpredict CLI prints."
);

/// The Python exception of an error, with the CLI's message (`error: {e:#}` without `error: `).
pub(crate) fn py_err(e: impl Into<anyhow::Error>) -> PyErr {
    LeadpredictError::new_err(format!("{:#}", e.into()))
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("LeadpredictError", m.py().get_type::<LeadpredictError>())?;
    road::register(m)?;
    predictor::register(m)?;
    follower::register(m)?;
    commands::register(m)?;
    #[cfg(feature = "sumo")]
    sumo::register(m)?;
    Ok(())
}
