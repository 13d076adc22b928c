//! The cart-pole's program (feature `cartpole`): the plant and features of
//! `examples/cartpole` (built without its host parts) replaying a trace that
//! `cartpole-sim trace` recorded (format version 2, plant `cartpole`).
//!
//! All a plant needs here: its planner type, the checks that the trace is one of this
//! planner's and was recorded with the baked weights (`cartpole::tuned`, which the
//! program flies: the swing-up's, or the budget planner's for a copy of
//! `cartpole-swingup-budget`), and a `static` planner built from the generated
//! constants (the trace's planner settings, its method included); the replay is
//! src/plant.rs.

use crate::plant::{self, Recorded};
use crate::same;
use cartpole::tuned::{CARTPOLE_SWINGUP, CARTPOLE_SWINGUP_BUDGET};
use cartpole::{CartPole, SwingUp, FEATURES, HORIZON};
use cortex_m_rt::entry;
use mpc_core::{Auto, AutoFeatures, DefaultMath, MathName, Mpc, SVector};

/// The constants `build.rs` generated from the trace (not every program uses every
/// one: this one does not name the state entries).
#[allow(dead_code)]
mod trace {
    use crate::plant::vector;
    use mpc_core::{Config, Error, SVector};
    include!(concat!(env!("OUT_DIR"), "/trace.rs"));
}

/// The cart-pole's planner: automatic derivatives of its dynamics and features, the
/// horizon `examples/cartpole` is built for, the math the features choose.
type Planner = Mpc<Auto<CartPole, 4, 1>, AutoFeatures<SwingUp, 6>, HORIZON, DefaultMath>;

/// Whether the trace's feature names are the cart-pole's, at compile time.
const fn same_features() -> bool {
    let mut i = 0;
    while i < FEATURES.len() {
        if !same(FEATURES[i], trace::FEATURE_NAMES[i]) {
            return false;
        }
        i += 1;
    }
    true
}

// The trace must be one of this planner's: its plant, sizes, features and math.
const _: () = {
    assert!(
        same(trace::PLANT, "cartpole"),
        "the trace is not of the cart-pole"
    );
    assert!(
        trace::K == HORIZON,
        "the trace's horizon is not cartpole::HORIZON"
    );
    assert!(
        trace::NX == 4 && trace::NU == 1 && trace::F == FEATURES.len(),
        "the trace's sizes are not the cart-pole's"
    );
    assert!(
        same_features(),
        "the trace's features are not cartpole::FEATURES"
    );
    assert!(
        same(trace::MATH, <DefaultMath as MathName>::NAME),
        "the trace's math is not the math the features choose"
    );
};

/// Whether `name` starts with `prefix`, at compile time.
const fn starts_with(name: &str, prefix: &str) -> bool {
    let (n, p) = (name.as_bytes(), prefix.as_bytes());
    if n.len() < p.len() {
        return false;
    }
    let mut i = 0;
    while i < p.len() {
        if n[i] != p[i] {
            return false;
        }
        i += 1;
    }
    true
}

/// The baked weights of the trace's scenario: `CARTPOLE_SWINGUP_BUDGET` for a copy of
/// `cartpole-swingup-budget` (the planner chosen for the M4F budget), else
/// `CARTPOLE_SWINGUP`.
const BAKED: [f32; 6] = if starts_with(trace::SCENARIO, "cartpole-swingup-budget") {
    CARTPOLE_SWINGUP_BUDGET
} else {
    CARTPOLE_SWINGUP
};

/// Whether the trace's weights are the baked ones, bit for bit, at compile time.
const fn same_weights() -> bool {
    let mut i = 0;
    while i < FEATURES.len() {
        if trace::WEIGHTS.data.0[0][i].to_bits() != BAKED[i].to_bits() {
            return false;
        }
        i += 1;
    }
    true
}

// The firmware flies the weights `cartpole-tuner bake` put into `cartpole::tuned`; the
// trace must have been recorded with them, or the check would compare two controllers.
const _: () = assert!(
    same_weights(),
    "the trace was recorded with other weights than its scenario's in cartpole::tuned: \
     re-record it with `firmware/check.sh --update-traces` after `cartpole-tuner bake`"
);

/// The weights the firmware plans with: the baked ones.
const WEIGHTS: SVector<f32, 6> = plant::vector(BAKED);

#[entry]
fn main() -> ! {
    // The planner and all its memory: a static, created at compile time.
    static mut PLANNER: Planner = Mpc::new(
        Auto(trace::PARAMS),
        AutoFeatures(SwingUp(trace::PARAMS)),
        trace::CONFIG,
    );

    let mut counts = [0u64; trace::STEPS];
    let recorded = Recorded {
        header: crate::output::PlantHeader {
            scenario: trace::SCENARIO,
            plant: trace::PLANT,
            math: trace::MATH,
            horizon: trace::K,
            states: trace::NX,
            controls: trace::NU,
            features: trace::F,
            steps: trace::STEPS,
        },
        control_names: &trace::CONTROL_NAMES,
        times: &trace::TIMES,
        states: &trace::STATES,
        controls: &trace::CONTROLS,
        faults: &trace::FAULTS,
    };
    plant::replay(PLANNER, &WEIGHTS, &recorded, &mut counts)
}
