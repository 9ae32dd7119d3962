//! The virtual Boombox: rigid-body drops of wooden blocks into the bin (rapier3d), and the impacts
//! they produce, for the acoustic part of the simulator to turn into sound.

pub mod dynamics;
pub mod error;

pub use dynamics::{
    BlockSizes, DropDynamics, DropStart, DynamicsConfig, MaterialRanges, Materials, StartRanges, StopReason,
    TraceSample, drop_rng, simulate_drop_dynamics, simulate_drop_from,
};
pub use error::{Result, SimError};
