//! The C interface `ocd_mass_*` of the damped point mass (`plant.rs` beside it: pushed by a
//! force, with the cost "reach position 1 with little effort").

pub use super::plant::{config, Mass, MassPlanner, Reach, MASS};
use mpc_core::{Auto, AutoCost, AutoFeatures};

/// The `uint64_t` words of the header's `ocd_mass_storage`: 65 hold the planner on a
/// 64-bit host, fewer on a Cortex-M4F; the build fails on a target where 80 do not.
pub const STORAGE_WORDS: usize = 80;

mpc_ffi::plant_api! {
    /// The point mass's C interface: `ocd_mass_init`, `ocd_mass_step`, ...
    pub mod ocd_mass {
        planner: MassPlanner,
        plant: Auto(MASS),
        cost: AutoFeatures(Reach),
        config: config(),
        features: <Reach as AutoCost<f32, 2, 1, 2>>::NAMES,
        storage_words: STORAGE_WORDS,
    }
}
