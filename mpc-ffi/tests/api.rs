//! The C functions called from Rust: the same controls as `mpc-core`, and every bad
//! pointer, size and alignment turned into its status code (including the misaligned
//! pointers a C test cannot make without undefined behaviour of its own).
// Tests group several checked calls in one `unsafe` block under one SAFETY comment.
#![allow(
    clippy::unwrap_used,
    clippy::indexing_slicing,
    clippy::multiple_unsafe_ops_per_block
)]

use core::f32::consts::FRAC_PI_2;
use core::ffi::{c_void, CStr};
use core::mem::{align_of, size_of, size_of_val};
use mpc_core::{
    safe_control, Agent, Config, Control, Driving, FeatureVec, Libm, Model, Observation, Planner,
};
use mpc_ffi::*;

const W1: [f32; 7] = [5.0, 0.0, 0.0, 0.0, 6.0, 50.0, 50.0];
const W3: [f32; 6] = [3.0, 0.0, 0.0, 2.0, 10.0, 10.0];

fn st(px: f32, py: f32, v: f32, h: f32) -> OcdState {
    OcdState { px, py, v, h }
}

fn obs1() -> OcdL3n1Obs {
    OcdL3n1Obs {
        t: 0,
        robot: st(0.0, -0.9, 0.8, FRAC_PI_2),
        others: [OcdAgent::constant_velocity(st(0.0, -0.6, 0.5, FRAC_PI_2))],
    }
}

/// A planner of the `ocd_l3n1_` shape in its storage type.
fn l3n1() -> Box<OcdL3n1Storage> {
    let mut mem = Box::new(OcdL3n1Storage::zeroed());
    let len = size_of_val(&*mem);
    // SAFETY: the box holds `len` writable bytes.
    let status = unsafe { ocd_l3n1_init(as_mem(&mut *mem), len, 1.0) };
    assert_eq!(status, OCD_OK);
    mem
}

fn as_mem<T>(x: &mut T) -> *mut c_void {
    (x as *mut T).cast()
}

/// `ocd_l3n1_step` on `mem`; the status and what it wrote into a control that starts
/// as `(1, 1)`.
fn step1(mem: *mut c_void, obs: *const OcdL3n1Obs, w: *const f32, n: usize) -> (i32, OcdControl) {
    let mut u = OcdControl {
        acc: 1.0,
        steer: 1.0,
    };
    // SAFETY: every pointer the tests pass is valid for its type or deliberately null or
    // misaligned, which the function checks before use.
    let status = unsafe { ocd_l3n1_step(mem, obs, w, n, &mut u) };
    (status, u)
}

fn safe() -> OcdControl {
    safe_control::<f32>().into()
}

#[test]
fn the_storage_types_hold_the_planners() {
    assert!(ocd_l3n1_size() <= size_of::<OcdL3n1Storage>());
    assert!(ocd_l3n1_align() <= align_of::<OcdL3n1Storage>());
    assert!(ocd_l2n2_size() <= size_of::<OcdL2n2Storage>());
    assert!(ocd_l2n2_align() <= align_of::<OcdL2n2Storage>());
    assert!(ocd_l3n1_align().is_power_of_two() && ocd_l2n2_align().is_power_of_two());
    // Exactly sized on this 64-bit host: no word wasted.
    assert!(size_of::<OcdL3n1Storage>() - ocd_l3n1_size() < 8);
    assert!(size_of::<OcdL2n2Storage>() - ocd_l2n2_size() < 8);
}

#[test]
fn init_refuses_null_small_misaligned_memory_and_a_bad_model_and_leaves_it_alone() {
    // SAFETY: null is checked first.
    let status = unsafe { ocd_l3n1_init(core::ptr::null_mut(), 4096, 1.0) };
    assert_eq!(status, OCD_ERR_NULL_POINTER);
    let mut big = [OcdL3n1Storage::zeroed(); 2];
    let base = as_mem(&mut big);
    let len = size_of_val(&big);
    // SAFETY: `base` is valid for `len` bytes; each call stays inside.
    unsafe {
        assert_eq!(
            ocd_l3n1_init(base, ocd_l3n1_size() - 1, 1.0),
            OCD_ERR_BUFFER_TOO_SMALL
        );
        assert_eq!(
            ocd_l3n1_init(base.byte_add(4), len - 4, 1.0),
            OCD_ERR_MISALIGNED
        );
        assert_eq!(
            ocd_l3n1_init(base.byte_add(1), len - 1, 1.0),
            OCD_ERR_MISALIGNED
        );
        assert_eq!(ocd_l3n1_init(base, len, f32::NAN), OCD_ERR_INVALID_MODEL);
        assert_eq!(
            ocd_l3n1_init(base, len, f32::INFINITY),
            OCD_ERR_INVALID_MODEL
        );
        assert_eq!(
            ocd_l2n2_init(base, ocd_l2n2_size() - 1, 1.2),
            OCD_ERR_BUFFER_TOO_SMALL
        );
    }
    assert!(
        big.iter().all(|s| s.words.iter().all(|&w| w == 0)),
        "memory untouched"
    );
    // At an offset that is a multiple of the alignment it works.
    // SAFETY: as above.
    let at = unsafe { base.byte_add(ocd_l3n1_align()) };
    // SAFETY: as above.
    let status = unsafe { ocd_l3n1_init(at, len - ocd_l3n1_align(), 1.0) };
    assert_eq!(status, OCD_OK);
    let (status, _) = step1(at, &obs1(), W1.as_ptr(), W1.len());
    assert_eq!(status, OCD_OK);
}

#[test]
fn steps_equal_the_core_planner_for_both_shapes() {
    // Scenario 1, off centre, the human with a known plan.
    let mut mem = l3n1();
    let plan = [
        OcdControl {
            acc: 0.3,
            steer: 0.1,
        },
        OcdControl {
            acc: -0.2,
            steer: 0.0,
        },
    ];
    let core_plan: Vec<Control> = plan.iter().map(|&u| u.into()).collect();
    let mut core =
        Planner::<5, 3, 1, Libm>::new(Model::paper(1.0), Driving::paper(), Config::paper());
    let w = FeatureVec::<3>::from_slice(&W1).unwrap();
    for (t, px) in [(0u32, 0.0f32), (1, 0.04), (2, -0.07)] {
        let mut obs = obs1();
        obs.t = t;
        obs.robot.px = px;
        obs.others[0].plan = plan.as_ptr();
        obs.others[0].plan_len = plan.len();
        obs.others[0].probability = 0.8;
        let (status, u) = step1(as_mem(&mut *mem), &obs, W1.as_ptr(), W1.len());
        let want = core
            .step(
                &Observation {
                    t,
                    robot: obs.robot.into(),
                    others: [Agent {
                        state: obs.others[0].state.into(),
                        plan: &core_plan,
                        probability: 0.8,
                    }],
                },
                &w,
            )
            .unwrap();
        assert_eq!(status, OCD_OK);
        assert_eq!(u.acc.to_bits(), want.acc.to_bits());
        assert_eq!(u.steer.to_bits(), want.steer.to_bits());
    }

    // Scenario 3's shape with two hypotheses.
    let mut mem = Box::new(OcdL2n2Storage::zeroed());
    let len = size_of_val(&*mem);
    // SAFETY: the box holds `len` writable bytes.
    let status = unsafe { ocd_l2n2_init(as_mem(&mut *mem), len, 1.2) };
    assert_eq!(status, OCD_OK);
    let pa = [
        OcdControl {
            acc: 0.0,
            steer: 0.0,
        },
        OcdControl {
            acc: 0.7,
            steer: 2.7,
        },
    ];
    let pb = [
        OcdControl {
            acc: 0.0,
            steer: 0.0,
        },
        OcdControl {
            acc: 0.7,
            steer: -2.7,
        },
    ];
    let human = st(0.0, -0.7, 0.8, FRAC_PI_2);
    let agent = |plan: &[OcdControl]| OcdAgent {
        state: human,
        plan: plan.as_ptr(),
        plan_len: plan.len(),
        probability: 0.5,
    };
    let obs = OcdL2n2Obs {
        t: 0,
        robot: st(0.0, -0.9, 1.0, FRAC_PI_2),
        others: [agent(&pa), agent(&pb)],
    };
    let mut u = OcdControl::default();
    // SAFETY: all pointers valid for their types.
    let status = unsafe { ocd_l2n2_step(as_mem(&mut *mem), &obs, W3.as_ptr(), W3.len(), &mut u) };
    let ca: Vec<Control> = pa.iter().map(|&u| u.into()).collect();
    let cb: Vec<Control> = pb.iter().map(|&u| u.into()).collect();
    let mut core =
        Planner::<5, 2, 2, Libm>::new(Model::paper(1.2), Driving::paper(), Config::paper());
    let want = core
        .step(
            &Observation {
                t: 0,
                robot: obs.robot.into(),
                others: [
                    Agent {
                        state: human.into(),
                        plan: &ca,
                        probability: 0.5,
                    },
                    Agent {
                        state: human.into(),
                        plan: &cb,
                        probability: 0.5,
                    },
                ],
            },
            &FeatureVec::<2>::from_slice(&W3).unwrap(),
        )
        .unwrap();
    assert_eq!(status, OCD_OK);
    assert_eq!(
        (u.acc.to_bits(), u.steer.to_bits()),
        (want.acc.to_bits(), want.steer.to_bits())
    );
}

#[test]
fn bad_pointers_give_codes_and_the_safe_control() {
    let mut mem = l3n1();
    let planner = as_mem(&mut *mem);
    let obs = obs1();
    let null_obs = core::ptr::null::<OcdL3n1Obs>();
    let w = W1.as_ptr();
    let n = W1.len();
    assert_eq!(
        step1(core::ptr::null_mut(), &obs, w, n),
        (OCD_ERR_NULL_POINTER, safe())
    );
    assert_eq!(
        step1(planner, null_obs, w, n),
        (OCD_ERR_NULL_POINTER, safe())
    );
    assert_eq!(
        step1(planner, &obs, core::ptr::null(), n),
        (OCD_ERR_NULL_POINTER, safe())
    );
    // SAFETY: each offset stays inside the object it starts from.
    let (mis_planner, mis_obs, mis_w) = unsafe {
        (
            planner.byte_add(4),
            (&raw const obs).byte_add(2),
            w.byte_add(1),
        )
    };
    assert_eq!(step1(mis_planner, &obs, w, n), (OCD_ERR_MISALIGNED, safe()));
    assert_eq!(step1(planner, mis_obs, w, n), (OCD_ERR_MISALIGNED, safe()));
    assert_eq!(step1(planner, &obs, mis_w, n), (OCD_ERR_MISALIGNED, safe()));
    assert_eq!(
        step1(planner, &obs, w, 6),
        (OCD_ERR_WRONG_FEATURE_COUNT, safe())
    );
    assert_eq!(
        step1(planner, &obs, w, usize::MAX),
        (OCD_ERR_WRONG_FEATURE_COUNT, safe())
    );

    // The plan pointer: null with entries, misaligned, or a length no memory holds.
    let plan = [OcdControl::default(); 3];
    let mut bad = obs;
    bad.others[0].plan = core::ptr::null();
    bad.others[0].plan_len = 2;
    assert_eq!(step1(planner, &bad, w, n), (OCD_ERR_NULL_POINTER, safe()));
    // SAFETY: inside `plan`.
    bad.others[0].plan = unsafe { plan.as_ptr().byte_add(2) };
    assert_eq!(step1(planner, &bad, w, n), (OCD_ERR_MISALIGNED, safe()));
    bad.others[0].plan = plan.as_ptr();
    bad.others[0].plan_len = usize::MAX;
    assert_eq!(
        step1(planner, &bad, w, n),
        (OCD_ERR_INVALID_ARGUMENT, safe())
    );
    // A null plan with no entries is constant velocity, as the docs say.
    bad.others[0].plan = core::ptr::null();
    bad.others[0].plan_len = 0;
    assert_eq!(step1(planner, &bad, w, n).0, OCD_OK);

    // `out`: nothing can be written to a null or misaligned one.
    // SAFETY: valid pointers but `out`, which is checked first.
    let status = unsafe { ocd_l3n1_step(planner, &obs, w, n, core::ptr::null_mut()) };
    assert_eq!(status, OCD_ERR_NULL_POINTER);
    let mut outs = [OcdControl {
        acc: 1.0,
        steer: 1.0,
    }; 2];
    // SAFETY: as above; the misaligned `out` lies inside `outs`.
    let status = unsafe { ocd_l3n1_step(planner, &obs, w, n, outs.as_mut_ptr().byte_add(2)) };
    assert_eq!(status, OCD_ERR_MISALIGNED);
    assert_eq!(
        outs,
        [OcdControl {
            acc: 1.0,
            steer: 1.0
        }; 2],
        "nothing written"
    );
}

#[test]
fn memory_that_is_not_a_planner_of_this_shape_is_refused() {
    let mut zeroed = OcdL3n1Storage::zeroed();
    let (status, u) = step1(as_mem(&mut zeroed), &obs1(), W1.as_ptr(), W1.len());
    assert_eq!((status, u), (OCD_ERR_NOT_INITIALIZED, safe()));

    let mut other = Box::new(OcdL2n2Storage::zeroed());
    let len = size_of_val(&*other);
    // SAFETY: the box holds `len` writable bytes.
    let status = unsafe { ocd_l2n2_init(as_mem(&mut *other), len, 1.2) };
    assert_eq!(status, OCD_OK);
    let (status, u) = step1(as_mem(&mut *other), &obs1(), W1.as_ptr(), W1.len());
    assert_eq!((status, u), (OCD_ERR_NOT_INITIALIZED, safe()));

    let mine = l3n1();
    let mut copy = *mine;
    let obs = OcdL2n2Obs {
        t: 0,
        robot: obs1().robot,
        others: [obs1().others[0]; 2],
    };
    let mut u = OcdControl::default();
    // SAFETY: all pointers valid; the memory holds the other shape, which is checked.
    let status = unsafe { ocd_l2n2_step(as_mem(&mut copy), &obs, W3.as_ptr(), W3.len(), &mut u) };
    assert_eq!((status, u), (OCD_ERR_NOT_INITIALIZED, safe()));
}

#[test]
fn car_step_is_the_core_dynamics_and_checks_its_input() {
    let model = Model::paper(1.0);
    let x = st(0.01, -0.5, 0.9, 1.5);
    for (u, mu) in [((0.5, 0.3), 0.2), ((9.0, -7.0), 0.2), ((0.0, 0.0), 0.0)] {
        let u = OcdControl {
            acc: u.0,
            steer: u.1,
        };
        let mut out = OcdState::default();
        // SAFETY: valid pointers.
        assert_eq!(unsafe { ocd_car_step(&x, &u, mu, &mut out) }, OCD_OK);
        let want: OcdState = model
            .car_step::<Libm>(&x.into(), &u.into(), mu, true)
            .into();
        assert_eq!(out, want);
        // In place.
        let mut y = x;
        let p = &raw mut y;
        // SAFETY: `p` is valid for reads and writes; the function reads before it writes.
        assert_eq!(unsafe { ocd_car_step(p, &u, mu, p) }, OCD_OK);
        assert_eq!(y, want);
    }
    assert_eq!(
        model.car_step::<Libm>(&x.into(), &Control::zero(), 0.2, true),
        model.robot_step::<Libm>(&x.into(), &Control::zero()),
        "friction 0.2 is the robot's dynamics"
    );
    let zero = OcdControl::default();
    let mut out = st(7.0, 7.0, 7.0, 7.0);
    let o = &raw mut out;
    // SAFETY: valid or null pointers, checked.
    unsafe {
        assert_eq!(
            ocd_car_step(core::ptr::null(), &zero, 0.0, o),
            OCD_ERR_NULL_POINTER
        );
        assert_eq!(
            ocd_car_step(&x, core::ptr::null(), 0.0, o),
            OCD_ERR_NULL_POINTER
        );
        assert_eq!(
            ocd_car_step(&x, &zero, 0.0, core::ptr::null_mut()),
            OCD_ERR_NULL_POINTER
        );
        assert_eq!(
            ocd_car_step(&x, &zero, 0.0, o.byte_add(1)),
            OCD_ERR_MISALIGNED
        );
        let nan = st(0.0, f32::NAN, 0.0, 0.0);
        assert_eq!(ocd_car_step(&nan, &zero, 0.0, o), OCD_ERR_NON_FINITE_STATE);
        let inf = OcdControl {
            acc: f32::INFINITY,
            steer: 0.0,
        };
        assert_eq!(ocd_car_step(&x, &inf, 0.0, o), OCD_ERR_INVALID_ARGUMENT);
        assert_eq!(ocd_car_step(&x, &zero, -0.1, o), OCD_ERR_INVALID_ARGUMENT);
        assert_eq!(
            ocd_car_step(&x, &zero, f32::NAN, o),
            OCD_ERR_INVALID_ARGUMENT
        );
    }
    assert_eq!(out, st(7.0, 7.0, 7.0, 7.0), "nothing written on error");
}

#[test]
fn status_strings_are_static_c_strings_of_the_library_texts() {
    for code in [-1, 0, 1, 2, 3, 4, 5, 16, 20, 28, 31, 99] {
        let p = ocd_status_str(code);
        assert!(!p.is_null());
        // SAFETY: the function returns a static NUL-terminated string.
        let s = unsafe { CStr::from_ptr(p) };
        assert_eq!(s, status_text(code));
    }
    // SAFETY: as above.
    let ok = unsafe { CStr::from_ptr(ocd_status_str(OCD_OK)) };
    assert_eq!(ok, c"ok");
}
