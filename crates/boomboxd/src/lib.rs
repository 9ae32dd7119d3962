//! The Boombox service's parts, as a library for its binary, tests and benchmarks: the config
//! ([`config`]), the pipeline from audio blocks to predictions ([`pipeline`]) and the outputs
//! ([`output`]: JSON lines, MCAP log, PNGs; [`grid`]: the picture of a run), and the TDoA-only
//! locator ([`tdoa`]); what a run reads against what it writes ([`paths`]).

pub mod config;
pub mod grid;
pub mod output;
pub mod paths;
pub mod pipeline;
pub mod tdoa;
