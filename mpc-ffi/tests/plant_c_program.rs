//! A C program against a `plant_api!` interface: `tests/c/test_mass.c`, compiled with the
//! header `ocd_mass::HEADER` writes (committed as `tests/c/ocd_mass.h`) and linked with
//! `libmass_ffi.a` (the static library of `examples/mass_ffi`), gets the same controls as
//! `mpc-core` run from Rust, bit for bit, and the error codes it should.
//!
//! The committed header is what `ocd_mass::HEADER` writes, byte for byte; regenerate it
//! with `OCD_FFI_WRITE_HEADER=1 cargo test -p mpc-ffi --test plant_c_program`. It
//! compiles cleanly as C99, C11 and C++11 (`-Wall -Wextra -Werror -pedantic`).
//!
//! The program is built and run as the car's is, by `tests/support/mod.rs`.
#![allow(
    clippy::unwrap_used,
    clippy::expect_used,
    clippy::panic,
    clippy::indexing_slicing
)]

#[allow(dead_code, unused_imports)]
#[path = "../examples/mass_ffi/mass.rs"]
mod mass;
#[allow(dead_code)]
#[path = "../examples/mass_ffi/plant.rs"]
mod plant;

use mass::{config, ocd_mass, MassPlanner, Reach, MASS};
use mpc_core::{Auto, AutoFeatures, Dynamics, Fault, Libm, SVector};
mod support;

use mpc_ffi::*;
use std::env;
use std::path::PathBuf;
use std::sync::OnceLock;
use support::manifest_dir;

type X = SVector<f32, 2>;
type U = SVector<f32, 1>;
type W = SVector<f32, 2>;

const WEIGHTS: [f32; 2] = [1.0, 0.1];
/// What the C program puts in a control buffer before a call.
const UNTOUCHED: f32 = 12345.0;

fn c_dir() -> PathBuf {
    manifest_dir().join("tests").join("c")
}

/// Builds and runs the C program once; its stdout.
fn c_output() -> &'static str {
    static OUTPUT: OnceLock<String> = OnceLock::new();
    OUTPUT.get_or_init(|| {
        // The program compiles against the header this build writes, so a stale
        // committed copy fails `committed_header_is_the_generated_one`, not this.
        let scratch = support::tmp_dir("mpc-ffi-plant-c");
        let include = scratch.join("include");
        std::fs::create_dir_all(&include).unwrap();
        std::fs::write(include.join("ocd_mass.h"), ocd_mass::HEADER.to_string()).unwrap();
        let lib = support::static_library(&["--example", "mass_ffi"], "mass_ffi");
        support::build_and_run(
            &c_dir().join("test_mass.c"),
            &[include, manifest_dir().join("include")],
            &lib,
            &scratch,
            "test_mass",
        )
    })
}

/// The C program's lines that start with `prefix `.
fn lines(prefix: &str) -> Vec<&'static str> {
    support::lines_of(c_output(), prefix)
}

fn direct() -> MassPlanner {
    MassPlanner::new(Auto(MASS), AutoFeatures(Reach), config())
}

/// The status and control of a direct step, as the C function reports them.
fn outcome(r: Result<U, Fault<U>>) -> (i32, f32) {
    match r {
        Ok(u) => (OCD_OK, u[0]),
        Err(f) => (status_of(f.error), f.control[0]),
    }
}

#[test]
fn committed_header_is_the_generated_one() {
    let generated = ocd_mass::HEADER.to_string();
    let path = c_dir().join("ocd_mass.h");
    if env::var_os("OCD_FFI_WRITE_HEADER").is_some_and(|v| v == "1") {
        std::fs::write(&path, &generated).unwrap();
    }
    let committed = std::fs::read_to_string(&path).unwrap();
    assert!(
        committed == generated,
        "mpc-ffi/tests/c/ocd_mass.h is stale; regenerate it with \
         `OCD_FFI_WRITE_HEADER=1 cargo test -p mpc-ffi --test plant_c_program` and commit it"
    );
    assert!(committed.is_ascii(), "the header is plain ASCII");
    for name in [
        "storage_size",
        "storage_align",
        "init",
        "step",
        "state_len",
        "control_len",
        "feature_count",
        "feature_name",
    ] {
        assert!(
            committed.contains(&format!("ocd_mass_{name}(")),
            "{name} is declared"
        );
    }
    assert!(committed.contains("#define OCD_MASS_STORAGE_WORDS 80\n"));
    assert!(committed.contains(" * - 0: distance\n * - 1: effort\n"));
}

/// Compiles a translation unit that includes the header twice (the include guard) and
/// uses it, with `compiler` and `args`, reading the source from stdin.
fn compile(compiler: &str, args: &[&str]) {
    let source = "#include \"ocd_mass.h\"\n#include \"ocd_mass.h\"\n\
        static ocd_mass_storage planner;\n\
        int main(void) {\n\
            const float x[OCD_MASS_STATE_LEN] = {0.0f, 0.0f};\n\
            const float w[OCD_MASS_FEATURE_COUNT] = {1.0f, 0.1f};\n\
            float u[OCD_MASS_CONTROL_LEN] = {0.0f};\n\
            if (ocd_mass_init(&planner, sizeof planner) != OCD_OK) return 1;\n\
            return ocd_mass_step(&planner, x, OCD_MASS_STATE_LEN, w, OCD_MASS_FEATURE_COUNT, \
                0u, u, OCD_MASS_CONTROL_LEN) != OCD_OK || ocd_mass_feature_name(0) == 0 \
                || ocd_status_str(OCD_OK) == 0;\n\
        }\n";
    support::syntax_check(
        compiler,
        args,
        &[c_dir(), manifest_dir().join("include")],
        source,
    );
}

#[test]
fn header_compiles_as_c_and_cpp_without_warnings() {
    let cc = env::var("CC").unwrap_or_else(|_| "cc".into());
    for std in ["-std=c99", "-std=c11"] {
        compile(&cc, &[std, "-x", "c"]);
    }
    let cxx = env::var("CXX").unwrap_or_else(|_| "c++".into());
    compile(&cxx, &["-std=c++11", "-x", "c++"]);
}

#[test]
fn lengths_names_and_storage_seen_from_c() {
    assert_eq!(
        lines("meta"),
        [
            "meta state_len 2",
            "meta control_len 1",
            "meta feature_count 2",
            "meta name 0 distance",
            "meta name 1 effort",
            "meta name 2 (null)",
            "meta storage_fits 1",
        ]
    );
}

#[test]
fn closed_loop_from_c_matches_rust_bit_for_bit() {
    let mut planner = direct();
    let w = W::from(WEIGHTS);
    let mut x = X::zeros();
    let mut expected = Vec::new();
    for t in 0..30 {
        let (status, u) = outcome(planner.plan(&x, &(), t, &w));
        assert_eq!(status, OCD_OK);
        x = Dynamics::step::<Libm>(&MASS, &x, &U::from([u]));
        expected.push(format!(
            "mass {t} {status} {:08x} {:08x} {:08x}",
            u.to_bits(),
            x[0].to_bits(),
            x[1].to_bits()
        ));
    }
    assert_eq!(lines("mass"), expected);
    assert!(x[0] > 0.5, "the mass moved towards the target: {x}");
}

#[test]
fn error_paths_from_c_give_their_codes_and_the_safe_control() {
    let x = X::from([0.25, -0.5]);
    let w = W::from(WEIGHTS);
    // What mpc-core says about the inputs the C program spoils.
    let core = |x: X, w: W| outcome(direct().plan(&x, &(), 3, &w));
    let safe = |status: i32| format!("{status} {:08x}", 0.0f32.to_bits());
    let untouched = |status: i32| format!("{status} {:08x}", UNTOUCHED.to_bits());
    let refused = |(status, u): (i32, f32)| {
        assert_ne!(status, OCD_OK);
        assert_eq!(u, 0.0, "the safe control");
        format!("{status} {:08x}", u.to_bits())
    };
    let no_control = |status: i32| format!("{status} -");
    let cases = [
        ("init_null", no_control(OCD_ERR_NULL_POINTER)),
        ("init_too_small", no_control(OCD_ERR_BUFFER_TOO_SMALL)),
        ("init_misaligned", no_control(OCD_ERR_MISALIGNED)),
        ("step_not_initialized", safe(OCD_ERR_NOT_INITIALIZED)),
        ("step_car_planner", safe(OCD_ERR_NOT_INITIALIZED)),
        ("car_step_mass_planner", no_control(OCD_ERR_NOT_INITIALIZED)),
        ("step_null_planner", safe(OCD_ERR_NULL_POINTER)),
        ("step_misaligned_planner", safe(OCD_ERR_MISALIGNED)),
        ("step_null_state", safe(OCD_ERR_NULL_POINTER)),
        ("step_null_weights", safe(OCD_ERR_NULL_POINTER)),
        ("step_null_out", no_control(OCD_ERR_NULL_POINTER)),
        ("step_short_state", safe(OCD_ERR_INVALID_ARGUMENT)),
        ("step_long_state", safe(OCD_ERR_INVALID_ARGUMENT)),
        ("step_short_weights", safe(OCD_ERR_WRONG_FEATURE_COUNT)),
        ("step_long_weights", safe(OCD_ERR_WRONG_FEATURE_COUNT)),
        ("step_no_control", untouched(OCD_ERR_INVALID_ARGUMENT)),
        ("step_long_control", untouched(OCD_ERR_INVALID_ARGUMENT)),
        ("step_nan_state", refused(core(X::from([f32::NAN, 0.0]), w))),
        (
            "step_infinite_state",
            refused(core(X::from([0.0, f32::INFINITY]), w)),
        ),
        (
            "step_nan_weights",
            refused(core(x, W::from([1.0, f32::NAN]))),
        ),
        ("step_zero_weights", refused(core(x, W::zeros()))),
    ];
    let expected: Vec<String> = cases
        .iter()
        .map(|(name, rest)| format!("error {name} {rest}"))
        .collect();
    assert_eq!(lines("error"), expected);

    // The refusals are the controller's own: each has its specific code.
    assert_eq!(
        core(X::from([f32::NAN, 0.0]), w).0,
        OCD_ERR_NON_FINITE_STATE
    );
    assert_eq!(
        core(x, W::from([1.0, f32::NAN])).0,
        OCD_ERR_NON_FINITE_WEIGHTS
    );
    assert_eq!(core(x, W::zeros()).0, OCD_ERR_ZERO_WEIGHTS);

    // A planner that refused steps plans on as a fresh one.
    let (status, u) = outcome(direct().plan(&x, &(), 5, &w));
    assert_eq!(
        lines("recovered"),
        [format!("recovered {status} {:08x}", u.to_bits())]
    );
}
