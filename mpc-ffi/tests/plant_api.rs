//! The C interface `plant_api!` generates, called from Rust: the point mass of
//! `examples/mass_ffi` (the same source the static library is built from) gets the same
//! controls through `ocd_mass_step` as from `mpc_core::Mpc` called directly, bit for bit,
//! and every bad pointer, size, alignment, length and input its status code with the
//! plant's safe control (including the misaligned float pointers a C test cannot make
//! without undefined behaviour of its own).
// Tests group several checked calls in one `unsafe` block under one SAFETY comment.
#![allow(
    clippy::unwrap_used,
    clippy::indexing_slicing,
    clippy::multiple_unsafe_ops_per_block
)]

#[allow(dead_code)]
#[path = "../examples/mass_ffi/mass.rs"]
mod mass;
#[allow(dead_code)]
#[path = "../examples/mass_ffi/plant.rs"]
mod plant;

use core::ffi::{c_void, CStr};
use core::mem::size_of_val;
use mass::{config, ocd_mass, Mass, MassPlanner, Reach, MASS, STORAGE_WORDS};
use mpc_core::{Auto, AutoFeatures, Config, Cost, Dynamics, Fault, Libm, SVector};
use mpc_ffi::plant::PlantApi;
use mpc_ffi::*;

type X = SVector<f32, 2>;
type U = SVector<f32, 1>;
type W = SVector<f32, 2>;

mpc_ffi::plant_api! {
    /// The same plant with a warm start, a second interface in the same program.
    #[allow(dead_code)]
    mod ocd_mass_warm {
        planner: MassPlanner,
        plant: Auto(MASS),
        cost: AutoFeatures(Reach),
        config: Config { warm_start: true, ..config() },
        features: ["distance", "effort"],
    }
}

mpc_ffi::plant_api! {
    /// A plant whose constants are invalid: `init` refuses it.
    #[allow(dead_code)]
    mod ocd_mass_bad_model {
        planner: MassPlanner,
        plant: Auto(Mass { dt: f64::NAN }),
        cost: AutoFeatures(Reach),
        config: config(),
        features: ["distance", "effort"],
    }
}

mpc_ffi::plant_api! {
    /// A configuration without iterations: `init` refuses it.
    #[allow(dead_code)]
    mod ocd_mass_no_iterations {
        planner: MassPlanner,
        plant: Auto(MASS),
        cost: AutoFeatures(Reach),
        config: Config { iterations: 0, ..config() },
        features: ["distance", "effort"],
    }
}

const WEIGHTS: [f32; 2] = [1.0, 0.1];
/// The point mass's safe control.
const SAFE: [f32; 1] = [0.0];
/// What a control buffer holds before a call, to tell "written" from "untouched".
const UNTOUCHED: [f32; 1] = [f32::NAN];

/// The planner `ocd_mass_init` should build, made here by hand.
fn direct() -> MassPlanner {
    MassPlanner::new(Auto(MASS), AutoFeatures(Reach), config())
}

/// Memory for one planner, as the header's `ocd_mass_storage`.
type Storage = [u64; STORAGE_WORDS];

fn as_mem<T>(x: &mut T) -> *mut c_void {
    (x as *mut T).cast()
}

/// A fresh `ocd_mass_` planner in its storage.
fn mass_planner() -> Box<Storage> {
    let mut mem = Box::new([0u64; STORAGE_WORDS]);
    let len = size_of_val(&*mem);
    // SAFETY: the box holds `len` writable bytes.
    assert_eq!(unsafe { ocd_mass::init(as_mem(&mut *mem), len) }, OCD_OK);
    mem
}

/// `ocd_mass_step` with the lengths of the arrays given; the status and the control
/// buffer, which starts as [`UNTOUCHED`].
fn step(mem: *mut c_void, x: &[f32], w: &[f32], t: u32) -> (i32, [f32; 1]) {
    let mut u = UNTOUCHED;
    // SAFETY: every pointer is valid for the length given with it.
    let status = unsafe {
        ocd_mass::step(
            mem,
            x.as_ptr(),
            x.len(),
            w.as_ptr(),
            w.len(),
            t,
            u.as_mut_ptr(),
            u.len(),
        )
    };
    (status, u)
}

/// The status and control of a direct step, as the C function reports them.
fn outcome(r: Result<U, Fault<U>>) -> (i32, [f32; 1]) {
    match r {
        Ok(u) => (OCD_OK, [u[0]]),
        Err(f) => (status_of(f.error), [f.control[0]]),
    }
}

fn bits(u: [f32; 1]) -> u32 {
    u[0].to_bits()
}

#[test]
fn lengths_and_names_are_the_plants_and_the_costs() {
    assert_eq!((ocd_mass::state_len(), ocd_mass::STATE_LEN), (2, 2));
    assert_eq!((ocd_mass::control_len(), ocd_mass::CONTROL_LEN), (1, 1));
    assert_eq!((ocd_mass::feature_count(), ocd_mass::FEATURE_COUNT), (2, 2));
    let cost = AutoFeatures(Reach);
    for i in 0..2 {
        let name = ocd_mass::feature_name(i);
        assert!(!name.is_null());
        // SAFETY: a non-null name is a static NUL-terminated string.
        let name = unsafe { CStr::from_ptr(name) };
        let expected = Cost::<f32, Auto<Mass, 2, 1>>::feature_name(&cost, i);
        assert_eq!(name.to_str().unwrap(), expected);
        // The same static string every time.
        assert_eq!(ocd_mass::feature_name(i), ocd_mass::feature_name(i));
    }
    for i in [2, 3, usize::MAX] {
        assert!(ocd_mass::feature_name(i).is_null(), "{i}");
    }
    // SAFETY: as above.
    let warm = unsafe { CStr::from_ptr(ocd_mass_warm::feature_name(1)) };
    assert_eq!(warm, c"effort");
}

#[test]
fn storage_fits_the_header_type_and_tags_differ() {
    let size = ocd_mass::storage_size();
    let align = ocd_mass::storage_align();
    assert!(size > size_of::<MassPlanner>() && size <= size_of::<Storage>());
    assert!(align.is_power_of_two() && align <= align_of::<Storage>());
    assert_eq!(ocd_mass_warm::storage_size(), size);
    assert_eq!(<ocd_mass::Api as PlantApi>::STORAGE_WORDS, Some(80));
    assert_eq!(<ocd_mass_warm::Api as PlantApi>::STORAGE_WORDS, None);

    let tags = [
        <ocd_mass::Api as PlantApi>::TAG,
        <ocd_mass_warm::Api as PlantApi>::TAG,
        <ocd_mass_bad_model::Api as PlantApi>::TAG,
        <ocd_mass_no_iterations::Api as PlantApi>::TAG,
    ];
    for (i, a) in tags.iter().enumerate() {
        assert_eq!(a >> 48, 0x5041, "never zero, never the car's");
        assert!(tags[..i].iter().all(|b| b != a), "{tags:x?}");
    }
}

#[test]
fn closed_loop_matches_mpc_bit_for_bit() {
    let mut mem = mass_planner();
    let mut planner = direct();
    let w = W::from(WEIGHTS);
    let mut x = X::zeros();
    let mut controls = Vec::new();
    for t in 0..30 {
        let (status, u) = step(as_mem(&mut *mem), x.as_slice(), &WEIGHTS, t);
        let expected = outcome(planner.plan(&x, &(), t, &w));
        assert_eq!((status, bits(u)), (expected.0, bits(expected.1)), "t = {t}");
        assert_eq!(status, OCD_OK);
        controls.push(u[0]);
        x = Dynamics::step::<Libm>(&MASS, &x, &U::from(u));
    }
    // The mass does something over the run, so the comparison means something.
    assert!(controls.windows(2).any(|p| p[0] != p[1]));
    assert!(x[0] > 0.5, "moved towards the target: {x}");
    // `planner()` is the planner `init` builds.
    let (status, u) = step(as_mem(&mut *mass_planner()), &[0.3, 0.1], &WEIGHTS, 7);
    let again = outcome(ocd_mass::planner().plan(&X::from([0.3, 0.1]), &(), 7, &w));
    assert_eq!((status, bits(u)), (again.0, bits(again.1)));
}

#[test]
fn init_refuses_null_short_and_misaligned_memory_and_leaves_it_alone() {
    let size = ocd_mass::storage_size();
    let mut big = [0xa5a5_a5a5_a5a5_a5a5u64; 200];
    let mem = as_mem(&mut big);
    // SAFETY: null is checked; every other pointer points into `big` with its true
    // remaining length or less.
    unsafe {
        assert_eq!(
            ocd_mass::init(core::ptr::null_mut(), size),
            OCD_ERR_NULL_POINTER
        );
        assert_eq!(ocd_mass::init(mem, size - 1), OCD_ERR_BUFFER_TOO_SMALL);
        assert_eq!(ocd_mass::init(mem, 0), OCD_ERR_BUFFER_TOO_SMALL);
        let odd = mem.cast::<u8>().add(4).cast::<c_void>();
        assert_eq!(ocd_mass::init(odd, size), OCD_ERR_MISALIGNED);
        assert_eq!(
            ocd_mass_bad_model::init(mem, size),
            OCD_ERR_INVALID_MODEL,
            "the plant's validate() refuses dt = NaN"
        );
        assert_eq!(
            ocd_mass_no_iterations::init(mem, size),
            OCD_ERR_ZERO_ITERATIONS
        );
    }
    assert!(big.iter().all(|w| *w == 0xa5a5_a5a5_a5a5_a5a5));
    // Exactly the size is enough, and the rest is not touched.
    // SAFETY: `big` holds more than `size` writable bytes.
    assert_eq!(unsafe { ocd_mass::init(mem, size) }, OCD_OK);
    assert!(big[size.div_ceil(8)..]
        .iter()
        .all(|w| *w == 0xa5a5_a5a5_a5a5_a5a5));
}

#[test]
fn step_refuses_bad_planners_with_the_safe_control() {
    let x = [0.0, 0.0];
    let mut zeroed: Storage = [0; STORAGE_WORDS];
    let mut car = OcdL3n1Storage::zeroed();
    // SAFETY: `car` holds `size_of_val(&car)` writable bytes.
    let status = unsafe { ocd_l3n1_init(as_mem(&mut car), size_of_val(&car), 1.0) };
    assert_eq!(status, OCD_OK);
    let mut warm: Storage = [0; STORAGE_WORDS];
    // SAFETY: `warm` holds `size_of_val(&warm)` writable bytes.
    let status = unsafe { ocd_mass_warm::init(as_mem(&mut warm), size_of_val(&warm)) };
    assert_eq!(status, OCD_OK);
    let mut mem = mass_planner();
    let odd = as_mem(&mut *mem)
        .cast::<u8>()
        .wrapping_add(4)
        .cast::<c_void>();

    let cases = [
        ("null", core::ptr::null_mut(), OCD_ERR_NULL_POINTER),
        ("misaligned", odd, OCD_ERR_MISALIGNED),
        ("zeroed", as_mem(&mut zeroed), OCD_ERR_NOT_INITIALIZED),
        ("the car's", as_mem(&mut car), OCD_ERR_NOT_INITIALIZED),
        (
            "another interface's",
            as_mem(&mut warm),
            OCD_ERR_NOT_INITIALIZED,
        ),
    ];
    for (name, planner, expected) in cases {
        assert_eq!(step(planner, &x, &WEIGHTS, 0), (expected, SAFE), "{name}");
    }

    // The other way round: the car and the other interface refuse this planner.
    let obs = OcdL3n1Obs {
        t: 0,
        robot: OcdState::default(),
        others: [OcdAgent::constant_velocity(OcdState::default())],
    };
    let w1 = [5.0, 0.0, 0.0, 0.0, 6.0, 50.0, 50.0];
    let mut u = OcdControl::default();
    // SAFETY: every pointer is valid for its type; `w1` has 7 entries.
    let status = unsafe { ocd_l3n1_step(as_mem(&mut *mem), &obs, w1.as_ptr(), 7, &mut u) };
    assert_eq!(status, OCD_ERR_NOT_INITIALIZED);
    let mut u = UNTOUCHED;
    // SAFETY: every pointer is valid for the length given with it.
    let status = unsafe {
        ocd_mass_warm::step(
            as_mem(&mut *mem),
            x.as_ptr(),
            2,
            WEIGHTS.as_ptr(),
            2,
            0,
            u.as_mut_ptr(),
            1,
        )
    };
    assert_eq!((status, u), (OCD_ERR_NOT_INITIALIZED, SAFE));
}

#[test]
fn step_refuses_bad_arguments_with_the_safe_control() {
    let mut mem = mass_planner();
    let planner = as_mem(&mut *mem);
    let x = [0.25f32, -0.5];
    // Floats at an odd address, inside a buffer of 8 floats.
    let buf = [0.0f32; 8];
    let odd = buf.as_ptr().cast::<u8>().wrapping_add(1).cast::<f32>();
    let null = core::ptr::null::<f32>();

    // (name, state, state_len, weights, weights_len, status)
    let cases = [
        (
            "null state",
            null,
            2,
            WEIGHTS.as_ptr(),
            2,
            OCD_ERR_NULL_POINTER,
        ),
        ("null weights", x.as_ptr(), 2, null, 2, OCD_ERR_NULL_POINTER),
        (
            "misaligned state",
            odd,
            2,
            WEIGHTS.as_ptr(),
            2,
            OCD_ERR_MISALIGNED,
        ),
        (
            "misaligned weights",
            x.as_ptr(),
            2,
            odd,
            2,
            OCD_ERR_MISALIGNED,
        ),
        (
            "short state",
            x.as_ptr(),
            1,
            WEIGHTS.as_ptr(),
            2,
            OCD_ERR_INVALID_ARGUMENT,
        ),
        (
            "long state",
            buf.as_ptr(),
            3,
            WEIGHTS.as_ptr(),
            2,
            OCD_ERR_INVALID_ARGUMENT,
        ),
        (
            "no state",
            x.as_ptr(),
            0,
            WEIGHTS.as_ptr(),
            2,
            OCD_ERR_INVALID_ARGUMENT,
        ),
        (
            "short weights",
            x.as_ptr(),
            2,
            WEIGHTS.as_ptr(),
            1,
            OCD_ERR_WRONG_FEATURE_COUNT,
        ),
        (
            "long weights",
            x.as_ptr(),
            2,
            buf.as_ptr(),
            3,
            OCD_ERR_WRONG_FEATURE_COUNT,
        ),
    ];
    for (name, state, state_len, weights, weights_len, expected) in cases {
        let mut u = UNTOUCHED;
        // SAFETY: every non-null, aligned pointer is valid for the length given with it.
        let status = unsafe {
            ocd_mass::step(
                planner,
                state,
                state_len,
                weights,
                weights_len,
                0,
                u.as_mut_ptr(),
                1,
            )
        };
        assert_eq!((status, u), (expected, SAFE), "{name}");
    }

    // A bad control buffer: the status, and nothing written.
    let mut out = [f32::NAN; 4];
    let odd_out = out.as_mut_ptr().cast::<u8>().wrapping_add(2).cast::<f32>();
    let out_cases = [
        (
            "null control",
            core::ptr::null_mut(),
            1,
            OCD_ERR_NULL_POINTER,
        ),
        ("misaligned control", odd_out, 1, OCD_ERR_MISALIGNED),
        ("no control", out.as_mut_ptr(), 0, OCD_ERR_INVALID_ARGUMENT),
        (
            "long control",
            out.as_mut_ptr(),
            2,
            OCD_ERR_INVALID_ARGUMENT,
        ),
    ];
    for (name, control, control_len, expected) in out_cases {
        // SAFETY: every non-null, aligned pointer is valid for the length given with it.
        let status = unsafe {
            ocd_mass::step(
                planner,
                x.as_ptr(),
                2,
                WEIGHTS.as_ptr(),
                2,
                0,
                control,
                control_len,
            )
        };
        assert_eq!(status, expected, "{name}");
        assert!(out.iter().all(|u| u.is_nan()), "{name}: nothing written");
    }
    // The bad control buffer is checked first, even with a bad planner.
    // SAFETY: null and misaligned pointers are checked before use.
    let status = unsafe {
        ocd_mass::step(
            core::ptr::null_mut(),
            null,
            0,
            null,
            0,
            0,
            core::ptr::null_mut(),
            1,
        )
    };
    assert_eq!(status, OCD_ERR_NULL_POINTER);

    // The planner's own refusals: its code and its safe control.
    let w = W::from(WEIGHTS);
    let refusals = [
        ("nan state", [f32::NAN, 0.0], WEIGHTS),
        ("infinite velocity", [0.0, f32::INFINITY], WEIGHTS),
        ("nan weights", x, [1.0, f32::NAN]),
        ("infinite weights", x, [f32::NEG_INFINITY, 1.0]),
        ("zero weights", x, [0.0, 0.0]),
    ];
    for (name, xs, ws) in refusals {
        let got = step(planner, &xs, &ws, 3);
        let expected = outcome(direct().plan(&X::from(xs), &(), 3, &W::from(ws)));
        assert_ne!(expected.0, OCD_OK, "{name}");
        assert_eq!(got, expected, "{name}");
        assert_eq!(got.1, SAFE, "{name}");
    }
    assert_eq!(
        step(planner, &[f32::NAN, 0.0], &WEIGHTS, 0).0,
        OCD_ERR_NON_FINITE_STATE
    );
    assert_eq!(step(planner, &x, &[0.0, 0.0], 0).0, OCD_ERR_ZERO_WEIGHTS);
    assert_eq!(
        step(planner, &x, &[f32::NAN, 0.0], 0).0,
        OCD_ERR_NON_FINITE_WEIGHTS
    );

    // After all that the planner plans as a fresh one.
    let (status, u) = step(planner, &x, &WEIGHTS, 5);
    let fresh = outcome(direct().plan(&X::from(x), &(), 5, &w));
    assert_eq!((status, bits(u)), (fresh.0, bits(fresh.1)));
}

#[test]
fn a_failed_step_keeps_the_warm_start() {
    let mut mem: Storage = [0; STORAGE_WORDS];
    // SAFETY: `mem` holds `size_of_val(&mem)` writable bytes.
    let status = unsafe { ocd_mass_warm::init(as_mem(&mut mem), size_of_val(&mem)) };
    assert_eq!(status, OCD_OK);
    let mut planner = MassPlanner::new(
        Auto(MASS),
        AutoFeatures(Reach),
        Config {
            warm_start: true,
            method: mpc_core::Method::Gradient,
            ..config()
        },
    );
    let w = W::from(WEIGHTS);
    let warm_step = |mem: &mut Storage, x: &[f32], t| {
        let mut u = UNTOUCHED;
        // SAFETY: every pointer is valid for the length given with it.
        let status = unsafe {
            ocd_mass_warm::step(
                as_mem(mem),
                x.as_ptr(),
                x.len(),
                WEIGHTS.as_ptr(),
                2,
                t,
                u.as_mut_ptr(),
                1,
            )
        };
        (status, bits(u))
    };
    let mut x = X::from([0.0, 0.0]);
    for t in 0..6 {
        if t == 3 {
            // A refused step in the middle: the warm start carries on from step 2.
            assert_eq!(
                warm_step(&mut mem, &[f32::NAN, 0.0], t),
                (OCD_ERR_NON_FINITE_STATE, 0)
            );
        }
        let (status, u) = warm_step(&mut mem, x.as_slice(), t);
        let expected = outcome(planner.plan(&x, &(), t, &w));
        assert_eq!((status, u), (expected.0, bits(expected.1)), "t = {t}");
        x = Dynamics::step::<Libm>(&MASS, &x, &U::from([f32::from_bits(u)]));
    }
}
