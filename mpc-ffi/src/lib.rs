//! `mpc-ffi`: the `mpc-core` controller behind a C interface.
//!
//! The crate builds as a static library (`libmpc_ffi.a`) with `extern "C"` functions and
//! a header, `include/ocd_mpc.h`, that `build.rs` generates with cbindgen from this file.
//! It offers the paper's two planner shapes, each the paper's planner (horizon 5, three
//! initializations, 100 gradient steps, [`mpc_core::Config::paper`]) with the paper's
//! model ([`mpc_core::Model::paper`]) and `libm` math ([`mpc_core::Libm`], the same bits
//! on the host and on a Cortex-M4F):
//!
//! | prefix | lanes | other cars | weights | paper scenarios |
//! |---|---|---|---|---|
//! | `ocd_l3n1_` | 3 | 1 | 7 | 1 and 2 |
//! | `ocd_l2n2_` | 2 | 2 (hypotheses) | 6 | 3 |
//!
//! For any other plant, [`plant_api!`] generates the same kind of interface from the
//! crate that defines the plant (see [Your own plant](#your-own-plant)).
//!
//! # Memory
//!
//! The caller owns the planner's memory; nothing is allocated. `ocd_l3n1_size()` and
//! `ocd_l3n1_align()` say what it needs, and `ocd_l3n1_storage` is a type with at least
//! that size and alignment on every target, for a `static` or a stack value.
//! `ocd_l3n1_init` checks the pointer, size and alignment and builds the planner there;
//! `ocd_l3n1_step` checks a tag that `init` wrote, so memory that was never initialized
//! (zeroed, say) or that holds the other shape is refused.
//!
//! # Status codes
//!
//! Every function that can fail returns an `int32_t` status: [`OCD_OK`] (0), an
//! interface error (a null or misaligned pointer, a buffer too small, memory not
//! initialized, an argument out of range: codes 1 to 15) or a controller error (the
//! `mpc_core::Error` variants: codes 16 to 31). [`ocd_status_str`] names each. A step
//! that fails still writes a control: the safe control of `mpc_core::safe_control`
//! (`acc = -4`, `steer = 0`), unless `out` itself is null or misaligned.
//!
//! # Safety
//!
//! Null, misaligned and too-small pointers are detected and reported, never
//! dereferenced. What a C interface cannot detect stays the caller's to uphold: a
//! non-null pointer must point to memory valid for the access its type says (a plan
//! pointer to `plan_len` controls), and one planner must not be used by two threads at
//! once. No function panics or allocates.
//!
//! # `std` or not
//!
//! With the default feature `std` the static library links `std`: a host build needs it,
//! since the host's precompiled `core` unwinds on panic and stable Rust builds no
//! unwinding `no_std` static library. Nothing here uses `std` otherwise. Without `std`
//! the crate is `no_std` and brings a halting panic handler (the code has no panicking
//! path; the handler only has to exist), for bare-metal targets, which abort on panic:
//! `cargo build -p mpc-ffi --no-default-features --target thumbv7em-none-eabihf`.
//!
//! # Your own plant
//!
//! The functions above spell out the car. A planner of any other plant, an
//! [`mpc_core::Mpc`] in `f32` whose cost needs no per-step context (`Context<'a> = ()`;
//! a plant written as `Dynamics` + `AutoCost` qualifies), gets a C interface from
//! [`plant_api!`], invoked in the user's own `staticlib` crate:
//!
//! ```text
//! mpc_ffi::plant_api! {
//!     /// The point mass for C.
//!     pub mod ocd_mass {
//!         planner: Mpc<Auto<Mass, 2, 1>, AutoFeatures<Reach, 2>, 10, Libm>,
//!         plant: Auto(Mass { dt: 0.1 }),
//!         cost: AutoFeatures(Reach),
//!         config: config(),
//!         features: ["distance", "effort"],
//!         storage_words: 80,
//!     }
//! }
//! ```
//!
//! exports `ocd_mass_storage_size`, `_storage_align`, `_init(storage, len)`,
//! `_step(planner, state, state_len, weights, weights_len, t, control_out, control_len)`
//! with flat `float` arrays, `_state_len`, `_control_len`, `_feature_count` and
//! `_feature_name(i)`, with the checks and status codes described above, and writes
//! their C header (`ocd_mass::HEADER`). The generic code behind them is in [`plant`];
//! `examples/mass_ffi` is such a crate, and `tests/plant_c_program.rs` links a C program
//! against it.
//!
//! # Examples
//!
//! The functions are C functions, so calling them from Rust is `unsafe`:
//!
//! ```
//! use core::f32::consts::FRAC_PI_2;
//! use mpc_ffi::*;
//!
//! let mut mem = OcdL3n1Storage::zeroed();
//! let len = core::mem::size_of_val(&mem);
//! let planner = (&raw mut mem).cast::<core::ffi::c_void>();
//! // SAFETY: `planner` points to `len` writable bytes.
//! assert_eq!(unsafe { ocd_l3n1_init(planner, len, 1.0) }, OCD_OK);
//!
//! let human = OcdAgent::constant_velocity(OcdState { px: 0.0, py: -0.6, v: 0.5, h: FRAC_PI_2 });
//! let obs = OcdL3n1Obs {
//!     t: 0,
//!     robot: OcdState { px: 0.0, py: -0.9, v: 0.8, h: FRAC_PI_2 },
//!     others: [human],
//! };
//! let weights = [5.0, 0.0, 0.0, 0.0, 6.0, 50.0, 50.0];
//! let mut u = OcdControl::default();
//! // SAFETY: every pointer is valid for its type; `weights` has 7 entries.
//! let status = unsafe { ocd_l3n1_step(planner, &obs, weights.as_ptr(), weights.len(), &mut u) };
//! assert_eq!(status, OCD_OK);
//! assert!(u.steer.abs() < 1e-3, "the true cost keeps to the centre lane");
//!
//! let nan = OcdL3n1Obs { robot: OcdState { px: f32::NAN, ..obs.robot }, ..obs };
//! // SAFETY: as above.
//! let status = unsafe { ocd_l3n1_step(planner, &nan, weights.as_ptr(), weights.len(), &mut u) };
//! assert_eq!(status, OCD_ERR_NON_FINITE_STATE);
//! assert_eq!((u.acc, u.steer), (-4.0, 0.0), "the safe control");
//! ```
#![cfg_attr(not(test), no_std)]
// The no-panic lints of Cargo.toml hold for the shipped code; tests may index and panic.
#![cfg_attr(test, allow(clippy::indexing_slicing, clippy::unwrap_used))]

#[cfg(all(feature = "std", not(test)))]
extern crate std;

pub mod plant;

use core::ffi::{c_char, c_void, CStr};
use core::mem::{align_of, offset_of, size_of};
use mpc_core::{
    safe_control, Agent, Config, Control, Driving, Error, FeatureVec, Libm, Model, Observation,
    Planner, State,
};

/// The planner's horizon: the number of predicted steps (both shapes).
pub const OCD_HORIZON: usize = 5;

/// Lanes of the `ocd_l3n1_` planner (paper scenarios 1 and 2).
pub const OCD_L3N1_LANES: usize = 3;
/// Other cars of the `ocd_l3n1_` planner.
pub const OCD_L3N1_CARS: usize = 1;
/// Cost weights of the `ocd_l3n1_` planner, in the order
/// `[speed, lane0, lane1, lane2, nearest, collision, fences]`.
pub const OCD_L3N1_FEATURES: usize = 7;
/// `ocd_l3n1_storage` is this many `uint64_t`.
pub const OCD_L3N1_STORAGE_WORDS: usize = 65;

/// Lanes of the `ocd_l2n2_` planner (paper scenario 3).
pub const OCD_L2N2_LANES: usize = 2;
/// Other cars (or hypotheses) of the `ocd_l2n2_` planner.
pub const OCD_L2N2_CARS: usize = 2;
/// Cost weights of the `ocd_l2n2_` planner, in the order
/// `[speed, lane0, lane1, nearest, collision, fences]`.
pub const OCD_L2N2_FEATURES: usize = 6;
/// `ocd_l2n2_storage` is this many `uint64_t`.
pub const OCD_L2N2_STORAGE_WORDS: usize = 73;

/// Success.
pub const OCD_OK: i32 = 0;
/// A required pointer is null.
pub const OCD_ERR_NULL_POINTER: i32 = 1;
/// The memory given for a planner is smaller than its `_size()`.
pub const OCD_ERR_BUFFER_TOO_SMALL: i32 = 2;
/// A pointer is not aligned for its type (planner memory: to its `_align()`).
pub const OCD_ERR_MISALIGNED: i32 = 3;
/// The planner memory was not initialized by this shape's `_init` (or holds the other
/// shape).
pub const OCD_ERR_NOT_INITIALIZED: i32 = 4;
/// An argument is out of its range: a plan longer than memory can hold, a non-finite
/// control or a negative or non-finite friction.
pub const OCD_ERR_INVALID_ARGUMENT: i32 = 5;
/// The robot's state has a NaN or infinite component.
pub const OCD_ERR_NON_FINITE_STATE: i32 = 16;
/// Another car's state has a NaN or infinite component.
pub const OCD_ERR_NON_FINITE_AGENT: i32 = 17;
/// Another car's known control plan has a NaN or infinite entry.
pub const OCD_ERR_NON_FINITE_AGENT_PLAN: i32 = 18;
/// A probability is NaN, infinite, negative or above one.
pub const OCD_ERR_INVALID_PROBABILITY: i32 = 19;
/// A weight is NaN or infinite.
pub const OCD_ERR_NON_FINITE_WEIGHTS: i32 = 20;
/// All weights are zero: there is no cost to minimize.
pub const OCD_ERR_ZERO_WEIGHTS: i32 = 21;
/// The weight vector has the wrong number of entries.
pub const OCD_ERR_WRONG_FEATURE_COUNT: i32 = 22;
/// The configuration asks for zero gradient iterations.
pub const OCD_ERR_ZERO_ITERATIONS: i32 = 23;
/// The learning rate is NaN, infinite, zero or negative.
pub const OCD_ERR_INVALID_LEARNING_RATE: i32 = 24;
/// There is no initialization to start from.
pub const OCD_ERR_NO_INITIALIZATIONS: i32 = 25;
/// An initial control is NaN or infinite.
pub const OCD_ERR_NON_FINITE_INITIALIZATION: i32 = 26;
/// A model constant is not finite or out of its range (`v_target` not finite).
pub const OCD_ERR_INVALID_MODEL: i32 = 27;
/// Every candidate plan overflowed: the input was finite but extreme.
pub const OCD_ERR_NUMERICAL_FAILURE: i32 = 28;
/// A controller error newer than this interface.
pub const OCD_ERR_CONTROLLER: i32 = 31;

/// A car's state `[px, py, v, h]`: lateral and forward position, speed, heading in
/// radians (`pi/2` is straight ahead).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OcdState {
    /// Lateral position (across the road; lanes are 0.1 wide).
    pub px: f32,
    /// Forward position.
    pub py: f32,
    /// Speed.
    pub v: f32,
    /// Heading in radians.
    pub h: f32,
}

/// A control `[acc, steer]`: acceleration and heading rate.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct OcdControl {
    /// Acceleration command.
    pub acc: f32,
    /// Steering command: the heading rate.
    pub steer: f32,
}

/// Another car (or hypothesis) as the robot observes it.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OcdAgent {
    /// Its current state.
    pub state: OcdState,
    /// Its known control plan, `plan_len` controls (may be null when `plan_len` is 0:
    /// constant velocity). The planner reads the first `OCD_HORIZON` entries; entries
    /// past the end count as zero.
    pub plan: *const OcdControl,
    /// The number of controls at `plan`.
    pub plan_len: usize,
    /// The probability that this car is real, in `[0, 1]` (1 for a car that certainly
    /// is).
    pub probability: f32,
}

/// What the robot observes at one step, for the `ocd_l3n1_` planner.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OcdL3n1Obs {
    /// The time step.
    pub t: u32,
    /// The robot's own state.
    pub robot: OcdState,
    /// The other car.
    pub others: [OcdAgent; OCD_L3N1_CARS],
}

/// What the robot observes at one step, for the `ocd_l2n2_` planner.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OcdL2n2Obs {
    /// The time step.
    pub t: u32,
    /// The robot's own state.
    pub robot: OcdState,
    /// The other cars or hypotheses.
    pub others: [OcdAgent; OCD_L2N2_CARS],
}

/// Memory for one `ocd_l3n1_` planner, large and aligned enough on every target. Pass
/// its address and `sizeof` to `ocd_l3n1_init`.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct OcdL3n1Storage {
    /// Opaque.
    pub words: [u64; OCD_L3N1_STORAGE_WORDS],
}

/// Memory for one `ocd_l2n2_` planner, large and aligned enough on every target. Pass
/// its address and `sizeof` to `ocd_l2n2_init`.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct OcdL2n2Storage {
    /// Opaque.
    pub words: [u64; OCD_L2N2_STORAGE_WORDS],
}

impl OcdL3n1Storage {
    /// All zero (not yet a planner: `ocd_l3n1_init` makes it one).
    pub const fn zeroed() -> Self {
        Self {
            words: [0; OCD_L3N1_STORAGE_WORDS],
        }
    }
}

impl OcdL2n2Storage {
    /// All zero (not yet a planner: `ocd_l2n2_init` makes it one).
    pub const fn zeroed() -> Self {
        Self {
            words: [0; OCD_L2N2_STORAGE_WORDS],
        }
    }
}

impl OcdAgent {
    /// A car that is certainly there and keeps its velocity (no plan).
    pub const fn constant_velocity(state: OcdState) -> Self {
        Self {
            state,
            plan: core::ptr::null(),
            plan_len: 0,
            probability: 1.0,
        }
    }
}

impl From<OcdState> for State {
    fn from(x: OcdState) -> Self {
        State::new(x.px, x.py, x.v, x.h)
    }
}

impl From<State> for OcdState {
    fn from(x: State) -> Self {
        OcdState {
            px: x.px,
            py: x.py,
            v: x.v,
            h: x.h,
        }
    }
}

impl From<OcdControl> for Control {
    fn from(u: OcdControl) -> Self {
        Control::new(u.acc, u.steer)
    }
}

impl From<Control> for OcdControl {
    fn from(u: Control) -> Self {
        OcdControl {
            acc: u.acc,
            steer: u.steer,
        }
    }
}

/// The status code of a controller error.
pub const fn status_of(error: Error) -> i32 {
    match error {
        Error::NonFiniteState => OCD_ERR_NON_FINITE_STATE,
        Error::NonFiniteAgent => OCD_ERR_NON_FINITE_AGENT,
        Error::NonFiniteAgentPlan => OCD_ERR_NON_FINITE_AGENT_PLAN,
        Error::InvalidProbability => OCD_ERR_INVALID_PROBABILITY,
        Error::NonFiniteWeights => OCD_ERR_NON_FINITE_WEIGHTS,
        Error::ZeroWeights => OCD_ERR_ZERO_WEIGHTS,
        Error::WrongFeatureCount => OCD_ERR_WRONG_FEATURE_COUNT,
        Error::ZeroIterations => OCD_ERR_ZERO_ITERATIONS,
        Error::InvalidLearningRate => OCD_ERR_INVALID_LEARNING_RATE,
        Error::NoInitializations => OCD_ERR_NO_INITIALIZATIONS,
        Error::NonFiniteInitialization => OCD_ERR_NON_FINITE_INITIALIZATION,
        Error::InvalidModel => OCD_ERR_INVALID_MODEL,
        Error::NumericalFailure => OCD_ERR_NUMERICAL_FAILURE,
        _ => OCD_ERR_CONTROLLER,
    }
}

/// The text of a status code, as a C string: the controller's codes say what
/// `mpc_core::Error::as_str` says.
pub const fn status_text(status: i32) -> &'static CStr {
    match status {
        OCD_OK => c"ok",
        OCD_ERR_NULL_POINTER => c"a required pointer is null",
        OCD_ERR_BUFFER_TOO_SMALL => c"the planner memory is too small",
        OCD_ERR_MISALIGNED => c"a pointer is not aligned for its type",
        OCD_ERR_NOT_INITIALIZED => {
            c"the planner memory is not an initialized planner of this shape"
        }
        OCD_ERR_INVALID_ARGUMENT => c"an argument is out of its range",
        OCD_ERR_NON_FINITE_STATE => c"the robot state is not finite",
        OCD_ERR_NON_FINITE_AGENT => c"another car's state is not finite",
        OCD_ERR_NON_FINITE_AGENT_PLAN => c"another car's control plan is not finite",
        OCD_ERR_INVALID_PROBABILITY => c"a probability is not in [0, 1]",
        OCD_ERR_NON_FINITE_WEIGHTS => c"a cost weight is not finite",
        OCD_ERR_ZERO_WEIGHTS => c"all cost weights are zero",
        OCD_ERR_WRONG_FEATURE_COUNT => c"the weight vector has the wrong number of features",
        OCD_ERR_ZERO_ITERATIONS => c"the planner is configured with zero iterations",
        OCD_ERR_INVALID_LEARNING_RATE => c"the learning rate is not a finite positive number",
        OCD_ERR_NO_INITIALIZATIONS => c"the planner has no initialization to start from",
        OCD_ERR_NON_FINITE_INITIALIZATION => c"an initial control is not finite",
        OCD_ERR_INVALID_MODEL => c"a model constant is not finite or out of range",
        OCD_ERR_NUMERICAL_FAILURE => c"every candidate plan overflowed",
        OCD_ERR_CONTROLLER => c"a controller error this interface has no code for",
        _ => c"unknown status code",
    }
}

/// A planner of the paper's configuration with `L` lanes and `N` other cars, behind the
/// tag that says `init` built it.
#[repr(C)]
struct Slot<const L: usize, const N: usize> {
    tag: u64,
    planner: Planner<OCD_HORIZON, L, N, Libm>,
}

impl<const L: usize, const N: usize> Slot<L, N> {
    /// `"OCDMPC"`, then the lanes and the cars: different for each shape.
    const TAG: u64 = 0x4f43_444d_5043_0000 | ((L as u64 & 0xff) << 8) | (N as u64 & 0xff);
}

// The storage types hold their planners on every target, and the C types match the
// core's: `OcdControl` and `Control<f32>` are both `repr(C)` pairs of `f32`.
const _: () = {
    assert!(size_of::<Slot<OCD_L3N1_LANES, OCD_L3N1_CARS>>() <= size_of::<OcdL3n1Storage>());
    assert!(align_of::<Slot<OCD_L3N1_LANES, OCD_L3N1_CARS>>() <= align_of::<OcdL3n1Storage>());
    assert!(size_of::<Slot<OCD_L2N2_LANES, OCD_L2N2_CARS>>() <= size_of::<OcdL2n2Storage>());
    assert!(align_of::<Slot<OCD_L2N2_LANES, OCD_L2N2_CARS>>() <= align_of::<OcdL2n2Storage>());
    assert!(OCD_L3N1_FEATURES == FeatureVec::<OCD_L3N1_LANES>::LEN);
    assert!(OCD_L2N2_FEATURES == FeatureVec::<OCD_L2N2_LANES>::LEN);
    assert!(size_of::<OcdControl>() == size_of::<Control>());
    assert!(align_of::<OcdControl>() == align_of::<Control>());
    assert!(offset_of!(OcdControl, acc) == offset_of!(Control, acc));
    assert!(offset_of!(OcdControl, steer) == offset_of!(Control, steer));
};

/// The C observation structs of the `N`-car shapes.
trait CObservation<const N: usize> {
    fn parts(&self) -> (u32, OcdState, &[OcdAgent; N]);
}

impl CObservation<OCD_L3N1_CARS> for OcdL3n1Obs {
    fn parts(&self) -> (u32, OcdState, &[OcdAgent; OCD_L3N1_CARS]) {
        (self.t, self.robot, &self.others)
    }
}

impl CObservation<OCD_L2N2_CARS> for OcdL2n2Obs {
    fn parts(&self) -> (u32, OcdState, &[OcdAgent; OCD_L2N2_CARS]) {
        (self.t, self.robot, &self.others)
    }
}

/// Builds the planner at `mem` after checking the pointer, the length and the model.
///
/// # Safety
///
/// A non-null `mem` must be valid for writes of `len` bytes.
unsafe fn init<const L: usize, const N: usize>(mem: *mut c_void, len: usize, v_target: f32) -> i32 {
    let slot = mem.cast::<Slot<L, N>>();
    if slot.is_null() {
        return OCD_ERR_NULL_POINTER;
    }
    if len < size_of::<Slot<L, N>>() {
        return OCD_ERR_BUFFER_TOO_SMALL;
    }
    if !slot.is_aligned() {
        return OCD_ERR_MISALIGNED;
    }
    let model = Model::paper(v_target);
    if !model.is_valid() {
        return OCD_ERR_INVALID_MODEL;
    }
    let planner = Planner::new(model, Driving::paper(), Config::paper());
    // SAFETY: `slot` is non-null and aligned (checked), and the caller promises `len`
    // writable bytes there, which is at least the size of a `Slot` (checked).
    unsafe {
        slot.write(Slot {
            tag: Slot::<L, N>::TAG,
            planner,
        })
    };
    OCD_OK
}

/// One step of the planner at `mem`; writes the control (the safe control on every
/// error) to `out` unless `out` itself is null or misaligned.
///
/// # Safety
///
/// Every non-null pointer must be valid for its access: `out` for a write of one
/// control, `mem` for `size_of::<Slot<L, N>>()` bytes that are either an initialized
/// planner or carry no matching tag, `obs` for a read, `weights` for `n_weights` reads,
/// each agent's `plan` for `plan_len` reads; and nothing else may access `mem` during
/// the call.
unsafe fn step<const L: usize, const N: usize, O: CObservation<N>>(
    mem: *mut c_void,
    obs: *const O,
    weights: *const f32,
    n_weights: usize,
    out: *mut OcdControl,
) -> i32 {
    if out.is_null() {
        return OCD_ERR_NULL_POINTER;
    }
    if !out.is_aligned() {
        return OCD_ERR_MISALIGNED;
    }
    // SAFETY: the caller's promises are `try_step`'s.
    let (status, u) = match unsafe { try_step::<L, N, O>(mem, obs, weights, n_weights) } {
        Ok(u) => (OCD_OK, u),
        Err(failed) => failed,
    };
    // SAFETY: `out` is non-null and aligned (checked) and the caller promises it is valid
    // for a write.
    unsafe { out.write(u.into()) };
    status
}

/// The checks and the step behind [`step`]: the control, or the status and the safe
/// control.
///
/// # Safety
///
/// As for [`step`].
unsafe fn try_step<const L: usize, const N: usize, O: CObservation<N>>(
    mem: *mut c_void,
    obs: *const O,
    weights: *const f32,
    n_weights: usize,
) -> Result<Control, (i32, Control)> {
    let fail = |status| (status, safe_control());
    let slot = mem.cast::<Slot<L, N>>();
    if slot.is_null() {
        return Err(fail(OCD_ERR_NULL_POINTER));
    }
    if !slot.is_aligned() {
        return Err(fail(OCD_ERR_MISALIGNED));
    }
    // SAFETY: `slot` is non-null and aligned (checked), and the caller promises its
    // bytes are readable. The tag is the first field of a `repr(C)` struct, so it sits at
    // `slot` itself, aligned; a `u64` is valid for any bits.
    let tag = unsafe { slot.cast::<u64>().read() };
    if tag != Slot::<L, N>::TAG {
        return Err(fail(OCD_ERR_NOT_INITIALIZED));
    }

    if obs.is_null() || weights.is_null() {
        return Err(fail(OCD_ERR_NULL_POINTER));
    }
    if !obs.is_aligned() || !weights.is_aligned() {
        return Err(fail(OCD_ERR_MISALIGNED));
    }
    if n_weights != FeatureVec::<L>::LEN {
        return Err(fail(OCD_ERR_WRONG_FEATURE_COUNT));
    }
    // SAFETY: non-null and aligned (checked); the caller promises a readable observation,
    // whose fields (floats, integers, raw pointers) are valid for any bits.
    let obs = unsafe { &*obs };
    // SAFETY: non-null and aligned (checked); the caller promises `n_weights` readable
    // floats, and `n_weights` is a handful (checked).
    let weights = unsafe { core::slice::from_raw_parts(weights, n_weights) };
    let weights = FeatureVec::<L>::from_slice(weights).map_err(|e| fail(status_of(e)))?;

    let (t, robot, agents) = obs.parts();
    let mut others = [Agent::constant_velocity(State::default()); N];
    for (dst, src) in others.iter_mut().zip(agents) {
        // SAFETY: the caller promises each plan pointer is valid for `plan_len` reads.
        *dst = unsafe { agent(src) }.map_err(fail)?;
    }
    let obs = Observation {
        t,
        robot: robot.into(),
        others,
    };
    // SAFETY: the tag says `init` built a `Slot<L, N>` here (the caller promises that
    // memory carrying the tag is a planner), and nothing else accesses it during the call.
    let slot = unsafe { &mut *slot };
    slot.planner
        .step(&obs, &weights)
        .map_err(|fault| (status_of(fault.error), fault.control))
}

/// The core's view of a C agent; checks the plan pointer.
///
/// # Safety
///
/// When `a.plan_len > 0` and `a.plan` is non-null, `a.plan` must be valid for reads of
/// `a.plan_len` controls for as long as the result is used.
unsafe fn agent<'a>(a: &OcdAgent) -> Result<Agent<'a>, i32> {
    let plan: &'a [Control] = if a.plan_len == 0 {
        &[]
    } else {
        let plan = a.plan.cast::<Control>();
        if plan.is_null() {
            return Err(OCD_ERR_NULL_POINTER);
        }
        if !plan.is_aligned() {
            return Err(OCD_ERR_MISALIGNED);
        }
        if a.plan_len > isize::MAX.unsigned_abs() / size_of::<Control>() {
            return Err(OCD_ERR_INVALID_ARGUMENT);
        }
        // SAFETY: non-null and aligned (checked), not longer than `isize::MAX` bytes
        // (checked), and the caller promises `plan_len` readable controls. `OcdControl`
        // and `Control<f32>` have the same layout (asserted above), and floats are valid
        // for any bits.
        unsafe { core::slice::from_raw_parts(plan, a.plan_len) }
    };
    Ok(Agent {
        state: a.state.into(),
        plan,
        probability: a.probability,
    })
}

/// The bytes an `ocd_l3n1_` planner needs (at most `sizeof(ocd_l3n1_storage)`).
#[no_mangle]
pub extern "C" fn ocd_l3n1_size() -> usize {
    size_of::<Slot<OCD_L3N1_LANES, OCD_L3N1_CARS>>()
}

/// The alignment an `ocd_l3n1_` planner needs (at most `_Alignof(ocd_l3n1_storage)`).
#[no_mangle]
pub extern "C" fn ocd_l3n1_align() -> usize {
    align_of::<Slot<OCD_L3N1_LANES, OCD_L3N1_CARS>>()
}

/// Builds an `ocd_l3n1_` planner (horizon 5, 3 lanes, 1 other car; the paper's planner
/// and model with target speed `v_target`) in the `len` bytes at `planner`. Allocates
/// nothing.
///
/// Returns `OCD_OK`; `OCD_ERR_NULL_POINTER` if `planner` is null,
/// `OCD_ERR_BUFFER_TOO_SMALL` if `len < ocd_l3n1_size()`, `OCD_ERR_MISALIGNED` if
/// `planner` is not a multiple of `ocd_l3n1_align()`, `OCD_ERR_INVALID_MODEL` if
/// `v_target` is not finite. On error the memory is left as it was. Initializing a
/// planner again starts it afresh.
///
/// # Safety
///
/// A non-null `planner` must be valid for writes of `len` bytes.
#[no_mangle]
pub unsafe extern "C" fn ocd_l3n1_init(planner: *mut c_void, len: usize, v_target: f32) -> i32 {
    // SAFETY: this function's contract is `init`'s.
    unsafe { init::<OCD_L3N1_LANES, OCD_L3N1_CARS>(planner, len, v_target) }
}

/// One control step of the `ocd_l3n1_` planner at `planner`: plans from `obs` with the
/// `n_weights` (= `OCD_L3N1_FEATURES`) cost weights at `weights` (normalized inside) and
/// writes the first control to `*out`.
///
/// Returns `OCD_OK`, or the error with the safe control (`acc = -4`, `steer = 0`) in
/// `*out`: a bad argument (`OCD_ERR_NULL_POINTER`, `OCD_ERR_MISALIGNED`,
/// `OCD_ERR_NOT_INITIALIZED`, `OCD_ERR_INVALID_ARGUMENT` for a plan length no memory
/// holds, `OCD_ERR_WRONG_FEATURE_COUNT` for another `n_weights`), checked first, or the
/// controller's refusal (`OCD_ERR_NON_FINITE_STATE` and the other controller codes).
/// When `out` is null or misaligned nothing is written. A failed step keeps the
/// planner's last plan.
///
/// # Safety
///
/// `planner` must be memory given to `ocd_l3n1_init` (or memory that carries no
/// planner tag, such as zeroed memory, which is refused), used by no one else during
/// the call; every other non-null pointer must be valid for its type (`weights` for
/// `n_weights` floats, each agent's `plan` for `plan_len` controls).
#[no_mangle]
pub unsafe extern "C" fn ocd_l3n1_step(
    planner: *mut c_void,
    obs: *const OcdL3n1Obs,
    weights: *const f32,
    n_weights: usize,
    out: *mut OcdControl,
) -> i32 {
    // SAFETY: this function's contract is `step`'s.
    unsafe { step::<OCD_L3N1_LANES, OCD_L3N1_CARS, _>(planner, obs, weights, n_weights, out) }
}

/// The bytes an `ocd_l2n2_` planner needs (at most `sizeof(ocd_l2n2_storage)`).
#[no_mangle]
pub extern "C" fn ocd_l2n2_size() -> usize {
    size_of::<Slot<OCD_L2N2_LANES, OCD_L2N2_CARS>>()
}

/// The alignment an `ocd_l2n2_` planner needs (at most `_Alignof(ocd_l2n2_storage)`).
#[no_mangle]
pub extern "C" fn ocd_l2n2_align() -> usize {
    align_of::<Slot<OCD_L2N2_LANES, OCD_L2N2_CARS>>()
}

/// Builds an `ocd_l2n2_` planner (horizon 5, 2 lanes, 2 other cars or hypotheses; the
/// paper's planner and model with target speed `v_target`) in the `len` bytes at
/// `planner`. Returns as `ocd_l3n1_init` does.
///
/// # Safety
///
/// A non-null `planner` must be valid for writes of `len` bytes.
#[no_mangle]
pub unsafe extern "C" fn ocd_l2n2_init(planner: *mut c_void, len: usize, v_target: f32) -> i32 {
    // SAFETY: this function's contract is `init`'s.
    unsafe { init::<OCD_L2N2_LANES, OCD_L2N2_CARS>(planner, len, v_target) }
}

/// One control step of the `ocd_l2n2_` planner at `planner`, with `n_weights`
/// (= `OCD_L2N2_FEATURES`) cost weights. Returns and writes `*out` as `ocd_l3n1_step`
/// does.
///
/// # Safety
///
/// As for `ocd_l3n1_step`, with memory given to `ocd_l2n2_init`.
#[no_mangle]
pub unsafe extern "C" fn ocd_l2n2_step(
    planner: *mut c_void,
    obs: *const OcdL2n2Obs,
    weights: *const f32,
    n_weights: usize,
    out: *mut OcdControl,
) -> i32 {
    // SAFETY: this function's contract is `step`'s.
    unsafe { step::<OCD_L2N2_LANES, OCD_L2N2_CARS, _>(planner, obs, weights, n_weights, out) }
}

/// One step of `dt = 0.1` of the paper's car dynamics from `*x` under `*u` with friction
/// `friction` (the robot's is 0.2; 0 with a zero control keeps the velocity), the
/// control clamped to the paper's limits; the state after it goes to `*out`. This is the
/// function the planner predicts with, for a C program that simulates the world.
///
/// Returns `OCD_OK`; `OCD_ERR_NULL_POINTER` or `OCD_ERR_MISALIGNED` for a bad pointer,
/// `OCD_ERR_NON_FINITE_STATE` for a NaN or infinite state, `OCD_ERR_INVALID_ARGUMENT`
/// for a non-finite control or a negative or non-finite friction. On error `*out` is
/// left as it was.
///
/// # Safety
///
/// Every non-null pointer must be valid for its type; `out` may equal `x`.
#[no_mangle]
pub unsafe extern "C" fn ocd_car_step(
    x: *const OcdState,
    u: *const OcdControl,
    friction: f32,
    out: *mut OcdState,
) -> i32 {
    if x.is_null() || u.is_null() || out.is_null() {
        return OCD_ERR_NULL_POINTER;
    }
    if !x.is_aligned() || !u.is_aligned() || !out.is_aligned() {
        return OCD_ERR_MISALIGNED;
    }
    // SAFETY: non-null and aligned (checked); the caller promises a readable state.
    let x = State::from(unsafe { x.read() });
    // SAFETY: non-null and aligned (checked); the caller promises a readable control.
    let u = Control::from(unsafe { u.read() });
    if !x.is_finite() {
        return OCD_ERR_NON_FINITE_STATE;
    }
    if !(u.is_finite() && friction.is_finite() && friction >= 0.0) {
        return OCD_ERR_INVALID_ARGUMENT;
    }
    // The target speed plays no part in the dynamics.
    let next = Model::paper(1.0).car_step::<Libm>(&x, &u, friction, true);
    // SAFETY: non-null and aligned (checked); the caller promises it is writable.
    unsafe { out.write(next.into()) };
    OCD_OK
}

/// A static, NUL-terminated English text for a status code (`"ok"` for `OCD_OK`,
/// `"unknown status code"` for a code no function returns). Never null.
#[no_mangle]
pub extern "C" fn ocd_status_str(status: i32) -> *const c_char {
    status_text(status).as_ptr()
}

/// Bare-metal builds (`--no-default-features`) need a panic handler. No code path here
/// panics (the crate denies the panicking constructs); should one ever, the core halts.
#[cfg(not(any(feature = "std", test)))]
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    loop {
        core::hint::spin_loop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ERRORS: [Error; 13] = [
        Error::NonFiniteState,
        Error::NonFiniteAgent,
        Error::NonFiniteAgentPlan,
        Error::InvalidProbability,
        Error::NonFiniteWeights,
        Error::ZeroWeights,
        Error::WrongFeatureCount,
        Error::ZeroIterations,
        Error::InvalidLearningRate,
        Error::NoInitializations,
        Error::NonFiniteInitialization,
        Error::InvalidModel,
        Error::NumericalFailure,
    ];

    #[test]
    fn every_controller_error_has_its_own_code_and_the_core_text() {
        let mut seen = [false; 32];
        for e in ERRORS {
            let code = status_of(e);
            assert!((16..31).contains(&code), "{e:?} -> {code}");
            let slot = usize::try_from(code).unwrap();
            assert!(!seen[slot], "{e:?} shares code {code}");
            seen[slot] = true;
            assert_eq!(status_text(code).to_str().unwrap(), e.as_str(), "{e:?}");
        }
    }

    #[test]
    fn every_code_has_a_text_and_unknown_codes_say_so() {
        let unknown = status_text(-1);
        assert_eq!(unknown, c"unknown status code");
        for code in [0, 1, 2, 3, 4, 5, 31] {
            assert_ne!(status_text(code), unknown, "{code}");
        }
        for code in [6, 15, 29, 30, 32, i32::MAX, i32::MIN] {
            assert_eq!(status_text(code), unknown, "{code}");
        }
    }

    #[test]
    fn tags_differ_between_shapes() {
        assert_ne!(Slot::<3, 1>::TAG, Slot::<2, 2>::TAG);
        assert_ne!(Slot::<3, 1>::TAG, 0);
    }
}
