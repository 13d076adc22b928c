//! Baking the results of a plant other than the car: the checked-in generated pair is
//! exactly what `tuner bake` makes of the checked-in results, the header compiles
//! warning-free, the module compiles with every warning an error, and names that give
//! the same constant, mixed plants and missing output paths are refused.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use tuner::bake::{generate, outputs, Baked};
mod support;
use support::root;

/// The result files at `paths`, read and checked for baking without rolling anything
/// out (plant `pendulum` is not one this crate can run: its layout is what is tested).
fn load(paths: &[PathBuf]) -> Result<Vec<Baked>, String> {
    tuner::bake::read_with_registry(&host_sim::Registry::car(), paths)
}

fn temp(name: &str) -> PathBuf {
    support::outside_dir("bake-plant", name)
}

const DATA: &str = "tuner/tests/data";
const RESULTS: [&str; 2] = ["pendulum-swing-up.json", "pendulum-balance.json"];

/// The checked-in results of plant `pendulum`, with the paths as the bake command
/// was given them (relative to the root):
///
/// ```sh
/// cargo run -p tuner -- bake tuner/tests/data/pendulum-swing-up.json \
///     tuner/tests/data/pendulum-balance.json \
///     --rust tuner/tests/data/pendulum.rs --header tuner/tests/data/pendulum.h
/// ```
fn pendulum() -> Vec<Baked> {
    support::baked(&RESULTS.map(|n| format!("{DATA}/{n}")))
}

#[test]
fn a_plants_baked_files_are_regenerated_byte_for_byte() {
    let (rust, header) = generate(&pendulum());
    let committed_rust =
        std::fs::read_to_string(root().join(DATA).join("pendulum.rs")).expect("pendulum.rs");
    let committed_header =
        std::fs::read_to_string(root().join(DATA).join("pendulum.h")).expect("pendulum.h");
    assert!(
        rust == committed_rust,
        "tuner/tests/data/pendulum.rs is stale: run the bake command in this file\n{rust}"
    );
    assert!(
        header == committed_header,
        "tuner/tests/data/pendulum.h is stale\n{header}"
    );
    for line in [
        "pub const SWING_UP: [f32; 3] = [",
        "pub const SWING_UP_FEATURES: [&str; 3] = [\"angle\", \"angular-velocity\", \"torque\"];",
        "pub const BALANCE: [f32; 3] = [",
        "/// Plant `pendulum`; feature order: angle, angular-velocity, torque.",
        "/// Result file: tuner/tests/data/pendulum-swing-up.json.",
    ] {
        assert!(rust.contains(line), "{line:?} in\n{rust}");
    }
    for line in [
        "#define OCD_SWING_UP_LEN 3",
        "#define OCD_SWING_UP_ANGLE 0",
        "#define OCD_SWING_UP_ANGULAR_VELOCITY 1",
        "#define OCD_SWING_UP_TORQUE 2",
        "static const float OCD_SWING_UP[OCD_SWING_UP_LEN] = {",
        "#define OCD_BALANCE_TORQUE 2",
    ] {
        assert!(header.contains(line), "{line:?} in\n{header}");
    }
    // The values are the best weights in f32, shortest round trip.
    let best = pendulum()[0].result.best.clone().expect("best");
    let values: Vec<String> = best
        .weights
        .iter()
        .map(|w| format!("{:?}f", *w as f32))
        .collect();
    assert!(header.contains(&values.join(", ")), "{header}");
    assert!(
        !header.contains("enum"),
        "no car lanes in another plant's header"
    );
}

#[test]
fn a_plants_header_compiles_with_all_warnings_as_errors() {
    let out = Command::new("cc")
        .args([
            "-fsyntax-only",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-std=c99",
            "-pedantic",
            "-x",
            "c",
            "-I",
        ])
        .arg(root().join(DATA))
        .arg("-")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .and_then(|mut child| {
            use std::io::Write as _;
            if let Some(mut stdin) = child.stdin.take() {
                stdin.write_all(
                    b"#include \"pendulum.h\"\n#include \"pendulum.h\"\n\
                      float torque(void) { return OCD_SWING_UP[OCD_SWING_UP_TORQUE]; }\n\
                      int len(void) { return OCD_BALANCE_LEN + OCD_BALANCE_ANGLE; }\n\
                      float first(void) { return OCD_BALANCE[0]; }\n",
                )?;
            }
            child.wait_with_output()
        })
        .expect("cc runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Compiles `module` as a library with every warning and missing docs an error.
fn rustc(module: &Path, out_dir: &Path) {
    let out = Command::new("rustc")
        .args([
            "--edition",
            "2021",
            "--crate-type",
            "lib",
            "--crate-name",
            "baked",
            "-D",
            "warnings",
            "-D",
            "missing_docs",
            "--out-dir",
        ])
        .arg(out_dir)
        .arg(module)
        .output()
        .expect("rustc runs");
    assert!(
        out.status.success(),
        "{}: {}",
        module.display(),
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Whether rustfmt leaves `module` as it is (`None` without rustfmt).
fn rustfmt_keeps(module: &Path) -> Option<bool> {
    let out = Command::new("rustfmt")
        .args(["--edition", "2021", "--check"])
        .arg(module)
        .output()
        .ok()?;
    Some(out.status.success())
}

#[test]
fn a_plants_module_compiles_with_all_warnings_as_errors_and_rustfmt_keeps_it() {
    let d = temp("rustc");
    let checked_in = root().join(DATA).join("pendulum.rs");
    rustc(&checked_in, &d);
    // Many features: lines too long for rustfmt carry `#[rustfmt::skip]`.
    let names: Vec<String> = (0..12).map(|i| format!("feature-number-{i}")).collect();
    let w: Vec<f64> = (0..12).map(|i| 0.1 + f64::from(i) / 7.0).collect();
    let long = edited(&d, "long.json", |v| {
        v["feature_names"] = serde_json::json!(names);
        v["baseline"]["weights"] = serde_json::json!(w);
        v["best"]["weights"] = serde_json::json!(w);
        for e in v["evaluations"].as_array_mut().expect("evaluations") {
            e["weights"] = serde_json::json!(w);
        }
    });
    let baked = load(&[long]).expect("the long result loads");
    let (rust, _) = generate(&baked);
    assert!(rust.contains("#[rustfmt::skip]"), "{rust}");
    let long_module = d.join("long.rs");
    std::fs::write(&long_module, &rust).expect("write");
    rustc(&long_module, &d);
    for module in [&checked_in, &long_module] {
        match rustfmt_keeps(module) {
            Some(keeps) => assert!(keeps, "rustfmt changes {}", module.display()),
            None => eprintln!("no rustfmt: formatting not checked"),
        }
    }
    let _ = std::fs::remove_dir_all(&d);
}

/// Writes `edit` of the checked-in swing-up result to `dir/name` and returns its path.
fn edited(dir: &Path, name: &str, edit: impl FnOnce(&mut serde_json::Value)) -> PathBuf {
    let text = std::fs::read_to_string(root().join(DATA).join(RESULTS[0])).expect("result");
    let mut v: serde_json::Value = serde_json::from_str(&text).expect("json");
    edit(&mut v);
    let path = dir.join(name);
    std::fs::write(&path, serde_json::to_string_pretty(&v).expect("json")).expect("write");
    path
}

#[test]
fn names_that_give_the_same_constant_mixed_plants_and_missing_paths_are_refused() {
    let d = temp("refuse");
    let good = root().join(DATA).join(RESULTS[0]);
    fn features(names: [&'static str; 3]) -> impl FnOnce(&mut serde_json::Value) {
        move |v| v["feature_names"] = serde_json::json!(names)
    }
    let cases: Vec<(Vec<PathBuf>, &str)> = vec![
        (
            vec![edited(
                &d,
                "same-feature.json",
                features(["angle", "angular-velocity", "angular_velocity"]),
            )],
            "OCD_SWING_UP_ANGULAR_VELOCITY",
        ),
        (
            vec![edited(&d, "len.json", features(["angle", "len", "torque"]))],
            "OCD_SWING_UP_LEN",
        ),
        (
            vec![
                good.clone(),
                edited(&d, "swing_up.json", |v| {
                    v["scenario"] = "swing_up".into();
                }),
            ],
            "both give the constant SWING_UP",
        ),
        (
            vec![
                good.clone(),
                edited(&d, "swing-up-features.json", |v| {
                    v["scenario"] = "swing-up-features".into();
                }),
            ],
            "SWING_UP_FEATURES",
        ),
        (
            vec![
                good.clone(),
                edited(&d, "comment.json", |v| {
                    v["scenario"] = "a */ b".into();
                }),
            ],
            "*/",
        ),
        (
            vec![good.clone(), root().join("results/finite-horizon.json")],
            "separately",
        ),
        (vec![good.clone(), good.clone()], "twice"),
    ];
    for (paths, needle) in &cases {
        let e = load(paths).expect_err(needle);
        assert!(e.contains(needle), "{needle:?} in {e}");
    }
    // Another plant's results need both output paths; the car's have defaults.
    let baked = load(std::slice::from_ref(&good)).expect("loads");
    let e = outputs(&baked, Some(Path::new("x.rs")), None).expect_err("no header");
    assert!(e.contains("--header") && e.contains("pendulum"), "{e}");
    let (r, h) = outputs(&baked, Some(Path::new("x.rs")), Some(Path::new("x.h"))).expect("given");
    assert_eq!((r, h), (PathBuf::from("x.rs"), PathBuf::from("x.h")));
    let car = load(&[root().join("results/finite-horizon.json")]).expect("car");
    // The defaults are the checkout's files (the test runs in tuner/, inside it).
    let (r, h) = outputs(&car, None, None).expect("defaults");
    let canon = |p: PathBuf| std::fs::canonicalize(p).expect("exists");
    assert_eq!(
        (canon(r), canon(h)),
        (
            canon(root().join(tuner::bake::RUST_OUT)),
            canon(root().join(tuner::bake::HEADER_OUT))
        )
    );
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn the_bake_command_writes_a_plants_files_to_the_paths_given() {
    let d = temp("cli");
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_tuner"))
            .current_dir(root())
            .args(args)
            .output()
            .expect("tuner runs")
    };
    let (rust, header) = (d.join("p.rs"), d.join("p.h"));
    let paths: Vec<String> = RESULTS.iter().map(|n| format!("{DATA}/{n}")).collect();
    // The car's program cannot roll a pendulum out, so it cannot check the claimed best:
    // refused, naming the way on, with or without the paths, and nothing written.
    let o = run(&["bake", &paths[0], &paths[1]]);
    assert_eq!(o.status.code(), Some(1));
    let mut args = vec!["bake", &paths[0], &paths[1], "--rust"];
    let (rs, hs) = (rust.display().to_string(), header.display().to_string());
    args.extend([rs.as_str(), "--header", hs.as_str()]);
    let o = run(&args);
    assert_eq!(o.status.code(), Some(1));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("plant pendulum, which this program does not know")
            && err.contains("the plant's own program"),
        "{err}"
    );
    assert!(!rust.exists() && !header.exists());
    let _ = std::fs::remove_dir_all(&d);
}
