//! The native module behind the `boombox_rs` Python package. Python code imports `boombox_rs`,
//! which re-exports these functions and classes with hand-written stubs.

mod args;
mod arrays;
mod bundle;
mod config;
mod errors;
mod events;
mod features;
mod geometry;
mod interrupt;
mod location;
mod pose;
mod resample;
mod ring;
mod scene;
mod session;
mod sim;
mod stream;

use pyo3::prelude::*;

/// The `boombox_rs._native` extension module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    // Rust log records and tracing events (tracing's `log` feature, no subscriber) go to Python's
    // `logging`, under the Rust target with `::` as `.` ("boombox_mcap.writer"). Loggers are
    // cached, levels are not, so a level set later in Python takes effect. A logger already
    // installed (the module initialised twice) stays.
    let logger = pyo3_log::Logger::new(m.py(), pyo3_log::Caching::Loggers)?;
    drop(logger.install());
    errors::register(m)?;
    m.add_class::<geometry::PyBoxGeometry>()?;
    m.add_class::<geometry::PyMicLayout>()?;
    m.add_class::<geometry::PyCameraModel>()?;
    m.add_class::<geometry::PyBoxDescription>()?;
    m.add_class::<config::PyFeatureConfig>()?;
    m.add_class::<events::PyDetectorConfig>()?;
    m.add_class::<events::PyEvent>()?;
    m.add_class::<events::PyEventDetector>()?;
    m.add_class::<ring::PyAudioRing>()?;
    m.add_function(wrap_pyfunction!(features::log_mel, m)?)?;
    m.add_function(wrap_pyfunction!(features::log_mel_batch, m)?)?;
    m.add_function(wrap_pyfunction!(features::mel_filters, m)?)?;
    m.add_function(wrap_pyfunction!(events::detect_events, m)?)?;
    m.add_function(wrap_pyfunction!(location::gcc_phat, m)?)?;
    m.add_function(wrap_pyfunction!(location::tdoa_locate, m)?)?;
    m.add_function(wrap_pyfunction!(location::tdoa_predict, m)?)?;
    m.add_function(wrap_pyfunction!(location::fit_wave_speed, m)?)?;
    m.add_class::<location::PyFirstImpactConfig>()?;
    m.add_function(wrap_pyfunction!(location::first_impact_delays, m)?)?;
    m.add_function(wrap_pyfunction!(location::locate_first_impact, m)?)?;
    m.add_function(wrap_pyfunction!(resample::resample, m)?)?;
    m.add_function(wrap_pyfunction!(scene::render, m)?)?;
    m.add_function(wrap_pyfunction!(scene::background, m)?)?;
    m.add_function(wrap_pyfunction!(scene::pose_from_mask, m)?)?;
    m.add_function(wrap_pyfunction!(scene::iou, m)?)?;
    m.add_function(wrap_pyfunction!(scene::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(scene::rgb_mask, m)?)?;
    m.add_function(wrap_pyfunction!(scene::depth_mask, m)?)?;
    m.add_function(wrap_pyfunction!(scene::yaw_period, m)?)?;
    m.add_function(wrap_pyfunction!(scene::guess_shape, m)?)?;
    m.add_function(wrap_pyfunction!(session::read_session, m)?)?;
    m.add_function(wrap_pyfunction!(session::recover_session, m)?)?;
    m.add_class::<stream::PySessionReader>()?;
    m.add_class::<sim::PyBoxConfig>()?;
    m.add_function(wrap_pyfunction!(sim::simulate_drop, m)?)?;
    m.add_function(wrap_pyfunction!(sim::simulate_session, m)?)?;
    m.add_function(wrap_pyfunction!(sim::simulate_dataset, m)?)?;
    m.add_function(wrap_pyfunction!(pose::decode_pose, m)?)?;
    m.add_function(wrap_pyfunction!(pose::render_pose, m)?)?;
    m.add_function(wrap_pyfunction!(pose::mirror_channels, m)?)?;
    m.add("POSE_ENTRIES", pose::entries())?;
    m.add_function(wrap_pyfunction!(bundle::bundle_metadata, m)?)?;
    m.add_function(wrap_pyfunction!(bundle::read_bundle_metadata, m)?)?;
    m.add("BUNDLE_METADATA_KEY", boombox_infer::BUNDLE_METADATA_KEY)?;
    m.add("BUNDLE_FORMAT_VERSION", boombox_infer::BUNDLE_FORMAT_VERSION)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
