//! The Boombox service's parts, as a library for its binary, tests and benchmarks, one job per
//! module:
//!
//! | module | job |
//! |---|---|
//! | [`calibrate`] | a box calibrated by tapping: prompts, checks, the fit, its description |
//! | [`cli`] | the command line: subcommands, options into the config, errors said once |
//! | [`config`] | `boomboxd.toml`: box, features, detector, capture, model, TDoA, outputs |
//! | [`serve`] | one run: the model, the outputs and the source opened, the loop until the end |
//! | [`pipeline`] | audio blocks to events, features and predictions |
//! | [`report`] | events matched with their truth, scored, and handed to the sinks |
//! | [`sinks`] | the outputs behind one [`sinks::Sink`] interface: JSON lines, table, MCAP log, PNGs, grid, the Foxglove live view |
//! | `robots` | the robot outputs: on a Zenoh session (feature `zenoh`) the ROS 2 node and the fleet's keys; over DDS (feature `dds`) the ROS 2 node |
//! | [`output`] | the JSON line of an event and the scores against the truth |
//! | `devices` | the input devices listed (feature `live`) |
//! | [`replay`] | many recorded sessions in parallel |
//! | [`record`] | a source's audio into a session MCAP |
//! | [`bench`] | the model and the pipeline timed |
//! | [`tdoa`] | the TDoA-only locator of the first impact |
//! | [`paths`] | what a run reads against what it writes; staging names |

pub mod bench;
pub mod calibrate;
pub mod cli;
pub mod config;
#[cfg(feature = "live")]
pub mod devices;
pub mod output;
pub mod paths;
pub mod pipeline;
pub mod record;
pub mod replay;
pub mod report;
#[cfg(any(feature = "zenoh", feature = "dds"))]
pub mod robots;
pub mod serve;
pub mod sinks;
pub mod tdoa;
