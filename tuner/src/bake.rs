//! Baking: tuned weights into Rust constants and a C header, with provenance,
//! deterministically (the same results give the same bytes: no timestamps, floats in
//! Rust's shortest round-trip form). Constant names follow [`trace_format::const_name`],
//! the rule the firmware's build script uses too.
//!
//! - The paper's car: `mpc_core::tuned` (one `Weights` constant per scenario) and
//!   `include/ocd_weights.h` (one array per scenario, and the feature indices of each
//!   road), the default paths [`RUST_OUT`] and [`HEADER_OUT`].
//! - Any other plant (a result with a `plant` key): a Rust module with, per scenario
//!   `<S>` (the scenario's [`const_name`]), `pub const <S>: [f32; F]` (the weights in
//!   feature order) and `pub const <S>_FEATURES: [&str; F]` (the feature names), and a
//!   C header with `#define OCD_<S>_LEN F`, one `#define OCD_<S>_<FEATURE> i` per
//!   feature and `static const float OCD_<S>[OCD_<S>_LEN]`, written where the caller
//!   says (there are no default paths).
//!
//! # Names
//!
//! A scenario, plant or feature name that goes into the generated files must be a
//! [`check_name`] name: 1 to 64 characters of ASCII letters, digits, `-`, `_` and `.`,
//! starting with a letter. Nothing else reaches a comment or a string (no `*/`, no
//! line break, no quote). Two names that give the same constant ([`const_name`]: `my-s`
//! and `my_s` both give `MY_S`, `a` and `a-len` both give `OCD_A_LEN`) are refused with
//! a message naming both, for the car's results as for any plant's.
//!
//! # Writing the pair
//!
//! [`write()`] writes the Rust module `R` and the header `H` as a pair, through
//! temporary files `R.tmp` and `H.tmp` beside them, in a fixed order: `R.tmp` written
//! and flushed to disk, `H.tmp` written and flushed, `R.tmp` renamed to `R`, `H.tmp`
//! renamed to `H` (the folders flushed after each rename). Killed at any moment, the
//! files are in one of three states:
//!
//! 1. the old pair, and possibly `R.tmp` and/or `H.tmp` (killed before the first
//!    rename): neither file changed;
//! 2. the new `R` with the old `H`, and `H.tmp` complete with no `R.tmp` beside it
//!    (killed between the two renames);
//! 3. the new pair (killed after the second rename).
//!
//! The next [`write()`] to the same paths first repairs ([`recover`]): `H.tmp` without
//! `R.tmp` is state 2, and is completed by renaming `H.tmp` to `H` (it was flushed
//! before the first rename); any other temporary file is an interrupted write and is
//! removed. So after a kill and the next bake's recovery, or after any bake that
//! returns, the pair is both new or both old, and no `.tmp` is left. [`pending`] tells
//! whether a pair needs that repair; the kill points ([`crate::kill::kill_point`])
//! are halfway through and after each temporary file and between and after the
//! renames.

use crate::result::SearchResult;
use host_sim::scenario::Scenario;
use host_sim::Registry;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use trace_format::const_name;

/// The default output paths, relative to the workspace root (the car's results only).
pub const RUST_OUT: &str = "mpc-core/src/driving/tuned.rs";
/// The default C header path (the car's results only).
pub const HEADER_OUT: &str = "include/ocd_weights.h";

/// The longest line rustfmt leaves alone; longer generated lines get `#[rustfmt::skip]`.
const RUSTFMT_WIDTH: usize = 100;

/// One result to bake.
#[derive(Clone, Debug)]
pub struct Baked {
    /// The result file (provenance): as given on the command line, or relative to the
    /// workspace root when it is inside the checkout ([`crate::outputs::shown_from_root`]).
    pub path: String,
    /// The result.
    pub result: SearchResult,
    /// The car scenario's number of lanes; `None` for a result of another plant.
    pub lanes: Option<usize>,
    /// Warnings for standard error ([`crate::result::SearchResult::task`]: the scenario
    /// at the recorded path differs from the copy embedded in the result).
    pub warnings: Vec<String>,
    /// The planner settings the weights were tuned for, in words (from the result's
    /// scenario; `None` where it cannot be loaded): a weight vector is tuned for one
    /// planner, and the controller that ships it needs the same.
    pub planner: Option<String>,
}

/// `task`'s planner settings in words: `horizon 10, 1 initialization x 100 iterations,
/// learning rate 0.3, gradient method`.
fn planner_words(task: &dyn host_sim::task::Task) -> Option<String> {
    let p = crate::cost_model::planner_settings(task).ok()?;
    Some(format!(
        "horizon {}, {} initialization{}{} x {} iterations, learning rate {}, {} method",
        p.horizon,
        p.inits,
        if p.inits == 1 { "" } else { "s" },
        if p.warm_start {
            " and the warm start"
        } else {
            ""
        },
        p.iterations,
        p.learning_rate,
        p.method
    ))
}

/// Text that goes into a comment of the generated files: no line breaks or other
/// control characters, and nothing that ends a C comment.
fn check_comment_text(what: &str, text: &str) -> Result<(), String> {
    if text.chars().any(char::is_control) || text.contains("*/") {
        return Err(format!(
            "{what} {text:?}: control characters and `*/` cannot go into the generated comments"
        ));
    }
    Ok(())
}

/// The longest name that goes into the generated files.
pub const MAX_NAME: usize = host_sim::scenario::MAX_NAME;

/// A name that goes into the generated files as a constant (through [`const_name`])
/// and into their comments and strings: 1 to [`MAX_NAME`] characters of ASCII
/// letters, digits, `-`, `_` and `.`, the first a letter; the rule every scenario's
/// name already meets when it is loaded ([`host_sim::scenario::check_name`]). `what`
/// says which name it is (`scenario`, `plant`, `feature`) for the error.
pub fn check_name(what: &str, name: &str) -> Result<(), String> {
    host_sim::scenario::check_name(what, name).map_err(|_| {
        format!(
            "{what} name {name:?} cannot be baked: a name is 1 to {MAX_NAME} ASCII letters, \
             digits, `-`, `_` and `.`, starting with a letter"
        )
    })
}

/// The held-out rule of baking: a result whose held-out check
/// ([`crate::result::Validation`]) has the best weights at or above the true weights'
/// cost is refused, naming both numbers, unless `allow_worse`. Returns warnings: a result
/// without a held-out check (written before `--validate`, or with `--validate 0`), and a
/// worse one baked with `allow_worse`.
pub fn check_validation(baked: &[Baked], allow_worse: bool) -> Result<Vec<String>, String> {
    let mut warnings = Vec::new();
    for b in baked {
        match &b.result.validation {
            None => warnings.push(format!(
                "{}: no held-out check (re-run `tuner search` with --validate to have one)",
                b.path
            )),
            Some(v) if !v.holds() => {
                let what = format!(
                    "{}: on {} held-out starts the best weights cost {} against {} for the \
                     true weights",
                    b.path,
                    v.starts.len(),
                    v.best,
                    v.true_weights
                );
                if allow_worse {
                    warnings.push(format!("{what}; baked anyway (--allow-worse)"));
                } else {
                    return Err(format!(
                        "{what}: not baked (pass --allow-worse to bake it anyway)"
                    ));
                }
            }
            Some(_) => {}
        }
    }
    Ok(warnings)
}

/// Reads and checks the result files: each must be a tuner result whose weight count
/// matches its scenario's features, no scenario may appear twice, the car's results
/// and other plants' are baked separately, every name is a [`check_name`] name, and no
/// two names may give the same constant.
///
/// A car result's scenario is the copy embedded in the result file (older files: the
/// scenario its `settings.scenario` names), so a result file bakes from any folder. A
/// result file inside the current checkout is named in the generated comments by its
/// path from the workspace root, so the same results give the same bytes from any
/// folder of the checkout.
pub fn load(paths: &[PathBuf]) -> Result<Vec<Baked>, String> {
    load_with_registry(&Registry::car(), paths)
}

/// [`load`], with the plants of `registry`: a result of another plant that it knows
/// and that embeds its scenario has that scenario checked too (it parses, with the
/// result's features; a warning when the file at the recorded path differs). A result
/// of a plant the registry does not know is baked from the result file alone.
///
/// Nothing in a result is taken on trust: each is checked by [`crate::verify::claimed`]
/// (its best is the lowest evaluation, its weights normalized, its starts the ones its
/// seed draws, and its best, true weights and held-out check roll out again to the
/// recorded values bit for bit), so a result of a plant `registry` does not know, or one
/// without its scenario, is refused.
pub fn load_with_registry(registry: &Registry, paths: &[PathBuf]) -> Result<Vec<Baked>, String> {
    let baked = read_with_registry(registry, paths)?;
    for (path, b) in paths.iter().zip(&baked) {
        crate::verify::claimed(registry, &b.result, path)?;
    }
    Ok(baked)
}

/// [`load_with_registry`] without rolling anything out ([`crate::verify::claimed`]):
/// the file, name and feature checks alone. For what is generated from results already
/// checked (the tests of the generated files' layout); `tuner bake` uses
/// [`load_with_registry`].
pub fn read_with_registry(registry: &Registry, paths: &[PathBuf]) -> Result<Vec<Baked>, String> {
    if paths.is_empty() {
        return Err("bake needs at least one result file".into());
    }
    let root = crate::outputs::workspace_root();
    let mut out: Vec<Baked> = Vec::new();
    for path in paths {
        let result = SearchResult::read(path).map_err(|e| e.to_string())?;
        let shown = crate::outputs::shown_from_root(path, root.as_deref());
        check_comment_text("the result file", &shown)?;
        check_name("scenario", &result.scenario).map_err(|e| format!("{}: {e}", path.display()))?;
        check_name("plant", &result.plant).map_err(|e| format!("{}: {e}", path.display()))?;
        for f in &result.feature_names {
            check_name("feature", f).map_err(|e| format!("{}: {e}", path.display()))?;
        }
        if let Some(w) = result.best.as_ref().map(|b| &b.weights) {
            host_sim::task::check_weights(w)
                .map_err(|e| format!("{}: best.weights: {e}", path.display()))?;
        }
        if out.iter().any(|b| b.result.scenario == result.scenario) {
            return Err(format!("scenario {} is given twice", result.scenario));
        }
        if let Some(first) = out.first() {
            if first.result.is_car() != result.is_car() {
                return Err(format!(
                    "{}: a result of plant {}, but {} is of plant {}: bake the car's results \
                     (mpc-core's Weights) and other plants' separately",
                    path.display(),
                    result.plant,
                    first.path,
                    first.result.plant
                ));
            }
        }
        if !result.is_car() {
            let (warnings, planner) =
                if result.scenario_toml.is_some() && registry.has_plant(&result.plant) {
                    let found = result.task(registry, path)?;
                    (found.warnings, planner_words(found.task.as_ref()))
                } else {
                    (Vec::new(), None)
                };
            let mut b = load_plant(path, result)?;
            b.path = shown;
            b.warnings = warnings;
            b.planner = planner;
            out.push(b);
            continue;
        }
        let found = result.task(registry, path)?;
        let scenario: &Scenario = found
            .task
            .car()
            .ok_or_else(|| format!("{}: its scenario is not one of the car's", path.display()))?;
        let best = result
            .best
            .as_ref()
            .ok_or_else(|| format!("{}: no best candidate (no evaluations)", path.display()))?;
        let n = scenario.num_features();
        if best.weights.len() != n || result.feature_names.len() != n {
            return Err(format!(
                "{}: {} weights, but scenario {} has {n} features ({} lanes)",
                path.display(),
                best.weights.len(),
                scenario.name,
                scenario.lanes
            ));
        }
        let expected: Vec<&str> = (0..n)
            .map(|i| mpc_core::feature_name(scenario.lanes, i))
            .collect();
        if result.feature_names != expected {
            return Err(format!(
                "{}: features {:?} do not match scenario {}'s {:?}",
                path.display(),
                result.feature_names,
                scenario.name,
                expected
            ));
        }
        let lanes = scenario.lanes;
        out.push(Baked {
            path: shown,
            result,
            lanes: Some(lanes),
            warnings: found.warnings,
            planner: planner_words(found.task.as_ref()),
        });
    }
    generic_names(&out)?;
    Ok(out)
}

/// A result of a plant other than the car: everything comes from the result file.
fn load_plant(path: &Path, result: SearchResult) -> Result<Baked, String> {
    let best = result
        .best
        .as_ref()
        .ok_or_else(|| format!("{}: no best candidate (no evaluations)", path.display()))?;
    if best.weights.len() != result.feature_names.len() {
        return Err(format!(
            "{}: {} weights for {} features",
            path.display(),
            best.weights.len(),
            result.feature_names.len()
        ));
    }
    check_comment_text("scenario", &result.scenario)?;
    check_comment_text("plant", &result.plant)?;
    for f in &result.feature_names {
        check_comment_text("feature", f)?;
    }
    Ok(Baked {
        path: path.display().to_string(),
        result,
        lanes: None,
        warnings: Vec::new(),
        planner: None,
    })
}

/// The constant names of the results, each with what it names: refuses two names that
/// give the same constant (in the Rust module or in the C header). The car's results
/// have no `_FEATURES` constant and no per-feature defines (their feature indices are
/// the `OCD_<L>LANES_*` enums, which start with a digit after `OCD_` and so meet no
/// scenario's constant).
fn generic_names(baked: &[Baked]) -> Result<(), String> {
    fn claim(map: &mut BTreeMap<String, String>, name: String, what: String) -> Result<(), String> {
        match map.get(&name) {
            Some(other) => Err(format!(
                "{other} and {what} both give the constant {name}: rename one"
            )),
            None => {
                map.insert(name, what);
                Ok(())
            }
        }
    }
    let mut rust: BTreeMap<String, String> = BTreeMap::new();
    let mut c: BTreeMap<String, String> = BTreeMap::new();
    for b in baked {
        let r = &b.result;
        let s = const_name(&r.scenario);
        let scenario = format!("scenario `{}`", r.scenario);
        claim(&mut rust, s.clone(), scenario.clone())?;
        claim(&mut c, format!("OCD_{s}"), scenario.clone())?;
        claim(
            &mut c,
            format!("OCD_{s}_LEN"),
            format!("the length of {scenario}"),
        )?;
        if b.lanes.is_some() {
            continue;
        }
        claim(
            &mut rust,
            format!("{s}_FEATURES"),
            format!("the feature names of {scenario}"),
        )?;
        for f in &r.feature_names {
            claim(
                &mut c,
                format!("OCD_{s}_{}", const_name(f)),
                format!("feature `{f}` of {scenario}"),
            )?;
        }
    }
    Ok(())
}

/// The weights as the controller uses them: `f32`, as the host casts them.
fn weights_f32(b: &Baked) -> Vec<f32> {
    b.result
        .best
        .as_ref()
        .map(|best| best.weights.iter().map(|w| *w as f32).collect())
        .unwrap_or_default()
}

fn provenance_lines(b: &Baked) -> Vec<String> {
    let r = &b.result;
    let best = r.best.as_ref().map_or(f64::NAN, |x| x.fitness);
    let mut lines = vec![
        format!(
            "Scenario `{}`, tuned by {} ({} evaluations on {} start(s), seed {}{}, {} math).",
            r.scenario,
            r.method.name(),
            r.evaluations.len(),
            r.starts.len(),
            r.settings.seed,
            if r.settings.wind { ", wind" } else { "" },
            r.settings.math.name()
        ),
        format!(
            "Fitness (mean true cost): best {best:?}, true weights {:?}{}.",
            r.baseline.fitness,
            r.reduction_percent()
                .map(|p| format!(" ({p:.1} % lower)"))
                .unwrap_or_default()
        ),
        format!("Result file: {}.", b.path),
    ];
    if let Some(p) = &b.planner {
        lines.push(format!("Tuned for the planner: {p}."));
    }
    if let Some(v) = &r.validation {
        lines.push(format!(
            "Held out ({} starts): best {:?}, true weights {:?}{}.",
            v.starts.len(),
            v.best,
            v.true_weights,
            if v.holds() {
                format!(" ({:.1} % lower)", 100.0 * (1.0 - v.best / v.true_weights))
            } else {
                " (worse: baked with --allow-worse)".to_owned()
            }
        ));
    }
    if let Some(c) = &r.provenance.git_commit {
        lines.push(format!(
            "Tuner {} at commit {c}.",
            r.provenance.crate_version
        ));
    }
    lines
}

/// Whether `baked` are the car's results (baked into `mpc-core`'s `Weights`).
fn all_car(baked: &[Baked]) -> bool {
    baked.iter().all(|b| b.lanes.is_some())
}

/// The generated Rust module: the car's `mpc_core::tuned` for the car's results,
/// otherwise the generic module (see the module docs).
pub fn rust_module(baked: &[Baked], command: &str) -> String {
    if all_car(baked) {
        car_rust_module(baked, command)
    } else {
        plant_rust_module(baked, command)
    }
}

/// The generated C header: the car's `ocd_weights.h` for the car's results, otherwise
/// the generic header (see the module docs).
pub fn c_header(baked: &[Baked], command: &str) -> String {
    if all_car(baked) {
        car_c_header(baked, command)
    } else {
        plant_c_header(baked, command)
    }
}

/// The plants of `baked`, in order of appearance, each once.
fn plants(baked: &[Baked]) -> Vec<&str> {
    let mut out: Vec<&str> = Vec::new();
    for b in baked {
        if !out.contains(&b.result.plant.as_str()) {
            out.push(&b.result.plant);
        }
    }
    out
}

/// `Plant: `p`.` or `Plants: `p`, `q`.`
fn plants_line(baked: &[Baked]) -> String {
    let plants: Vec<String> = plants(baked).iter().map(|p| format!("`{p}`")).collect();
    let label = if plants.len() == 1 { "Plant" } else { "Plants" };
    format!("{label}: {}.", plants.join(", "))
}

/// `items` as a Rust array on one line, after `head` (`pub const X: [T; F] = `), with
/// `#[rustfmt::skip]` before it if rustfmt would break it.
fn rust_array_line(s: &mut String, head: &str, items: &[String]) {
    let line = format!("{head}[{}];", items.join(", "));
    if line.len() > RUSTFMT_WIDTH {
        let _ = writeln!(s, "#[rustfmt::skip]");
    }
    let _ = writeln!(s, "{line}");
}

fn plant_rust_module(baked: &[Baked], command: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "// generated by `{command}`; do not edit.");
    let _ = writeln!(
        s,
        "//! Tuned surrogate cost weights, baked from tuner results: one array per scenario, in\n\
         //! feature order (cost weights, unit length), and its feature names. {}",
        plants_line(baked)
    );
    for b in baked {
        let name = const_name(&b.result.scenario);
        let w = weights_f32(b);
        let names = &b.result.feature_names;
        let _ = writeln!(s);
        for line in provenance_lines(b) {
            let _ = writeln!(s, "/// {line}");
        }
        let _ = writeln!(s, "///");
        let _ = writeln!(
            s,
            "/// Plant `{}`; feature order: {}.",
            b.result.plant,
            names.join(", ")
        );
        let values: Vec<String> = w.iter().map(|x| format!("{x:?}")).collect();
        rust_array_line(
            &mut s,
            &format!("pub const {name}: [f32; {}] = ", w.len()),
            &values,
        );
        let _ = writeln!(s);
        let _ = writeln!(s, "/// The feature names of [`{name}`], in order.");
        let quoted: Vec<String> = names.iter().map(|n| format!("{n:?}")).collect();
        rust_array_line(
            &mut s,
            &format!("pub const {name}_FEATURES: [&str; {}] = ", names.len()),
            &quoted,
        );
    }
    s
}

fn plant_c_header(baked: &[Baked], command: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "/* generated by `{command}`; do not edit. */");
    let _ = writeln!(
        s,
        "/* Tuned surrogate cost weights, one array per scenario, in feature order (cost\n * \
         weights, unit length), with the index of each feature. {} */\n#pragma once",
        plants_line(baked)
    );
    for b in baked {
        let name = const_name(&b.result.scenario);
        let w = weights_f32(b);
        let names = &b.result.feature_names;
        let _ = writeln!(s);
        let _ = writeln!(s, "/*");
        for line in provenance_lines(b) {
            let _ = writeln!(s, " * {line}");
        }
        let _ = writeln!(
            s,
            " * Plant `{}`; feature order: {}.",
            b.result.plant,
            names.join(", ")
        );
        let _ = writeln!(s, " */");
        let _ = writeln!(s, "#define OCD_{name}_LEN {}", w.len());
        for (i, f) in names.iter().enumerate() {
            let _ = writeln!(s, "#define OCD_{name}_{} {i}", const_name(f));
        }
        let values: Vec<String> = w.iter().map(|x| c_float(*x)).collect();
        let _ = writeln!(
            s,
            "static const float OCD_{name}[OCD_{name}_LEN] = {{{}}};",
            values.join(", ")
        );
    }
    s
}

/// The car's Rust module, `mpc_core::tuned`.
fn car_rust_module(baked: &[Baked], command: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "// generated by `{command}`; do not edit.");
    s.push_str(
        "//! Tuned surrogate cost weights, baked from tuner results: one constant per\n\
         //! scenario, of the planner's weight type, in feature order. Pass one to\n\
         //! [`crate::Planner::step`] as the weights.\n\n\
         use crate::driving::Weights;\n",
    );
    for b in baked {
        let w = weights_f32(b);
        let lanes = b.lanes.unwrap_or_default();
        let names: Vec<&str> = (0..w.len())
            .map(|i| mpc_core::feature_name(lanes, i))
            .collect();
        let _ = writeln!(s);
        for line in provenance_lines(b) {
            let _ = writeln!(s, "/// {line}");
        }
        let _ = writeln!(s, "///");
        let _ = writeln!(s, "/// Feature order: {}.", names.join(", "));
        let lane_weights: Vec<String> = w[1..=lanes].iter().map(|x| format!("{x:?}")).collect();
        let _ = writeln!(
            s,
            "pub const {}: Weights<{}> = Weights::new(\n    {:?},\n    [{}],\n    {:?},\n    {:?},\n    {:?},\n);",
            const_name(&b.result.scenario),
            lanes,
            w[0],
            lane_weights.join(", "),
            w[lanes + 1],
            w[lanes + 2],
            w[lanes + 3]
        );
    }
    s
}

/// A C float literal with the shortest round-trip digits.
fn c_float(x: f32) -> String {
    format!("{x:?}f")
}

/// The car's C header, `ocd_weights.h`.
fn car_c_header(baked: &[Baked], command: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "/* generated by `{command}`; do not edit. */");
    s.push_str(
        "/* Tuned surrogate cost weights for the ocd-mpc controller, one array per scenario,\n * \
         in feature order (cost weights, unit length). */\n#pragma once\n",
    );
    let mut lane_counts: Vec<usize> = baked.iter().filter_map(|b| b.lanes).collect();
    lane_counts.sort_unstable();
    lane_counts.dedup();
    for lanes in lane_counts {
        let _ = writeln!(s, "\n/* Feature indices of a {lanes}-lane road. */");
        let _ = writeln!(s, "enum ocd_feature_{lanes}lanes {{");
        for i in 0..lanes + 4 {
            let _ = writeln!(
                s,
                "    OCD_{lanes}LANES_{} = {i},",
                mpc_core::feature_name(lanes, i).to_ascii_uppercase()
            );
        }
        let _ = writeln!(s, "    OCD_{lanes}LANES_FEATURES = {}", lanes + 4);
        let _ = writeln!(s, "}};");
    }
    for b in baked {
        let name = const_name(&b.result.scenario);
        let w = weights_f32(b);
        let _ = writeln!(s);
        let _ = writeln!(s, "/*");
        for line in provenance_lines(b) {
            let _ = writeln!(s, " * {line}");
        }
        let lanes = b.lanes.unwrap_or_default();
        let names: Vec<&str> = (0..w.len())
            .map(|i| mpc_core::feature_name(lanes, i))
            .collect();
        let _ = writeln!(s, " * Feature order: {}.", names.join(", "));
        let _ = writeln!(s, " */");
        let _ = writeln!(s, "#define OCD_{name}_LEN {}", w.len());
        let values: Vec<String> = w.iter().map(|x| c_float(*x)).collect();
        let _ = writeln!(
            s,
            "static const float OCD_{name}[OCD_{name}_LEN] = {{{}}};",
            values.join(", ")
        );
    }
    s
}

/// The Rust module and the C header for `baked`, as made by `tuner bake <args>`.
pub fn generate(baked: &[Baked]) -> (String, String) {
    let args: Vec<&str> = baked.iter().map(|b| b.path.as_str()).collect();
    let command = format!("tuner bake {}", args.join(" "));
    (rust_module(baked, &command), c_header(baked, &command))
}

/// Where to write the Rust module and the C header of `baked`: the paths given
/// (relative to the current folder), or for the car's results the defaults [`RUST_OUT`]
/// and [`HEADER_OUT`] in the workspace root of the current folder
/// ([`crate::outputs::workspace_root`]); outside a checkout there is no default, and
/// another plant's results always need both paths.
pub fn outputs(
    baked: &[Baked],
    rust: Option<&Path>,
    header: Option<&Path>,
) -> Result<(PathBuf, PathBuf), String> {
    if all_car(baked) {
        if let (Some(r), Some(h)) = (rust, header) {
            return Ok((r.to_owned(), h.to_owned()));
        }
        let root = crate::outputs::workspace_root().ok_or_else(|| {
            let here = std::env::current_dir()
                .map(|d| d.display().to_string())
                .unwrap_or_else(|_| ".".into());
            format!(
                "not in an ocd-mpc checkout (no workspace Cargo.toml with mpc-core/ in {here} \
                 or above it), so there is no default for {}: give --rust <file.rs> and \
                 --header <file.h>",
                match (rust, header) {
                    (None, None) => format!("--rust ({RUST_OUT}) and --header ({HEADER_OUT})"),
                    (Some(_), _) => format!("--header ({HEADER_OUT})"),
                    (None, Some(_)) => format!("--rust ({RUST_OUT})"),
                }
            )
        })?;
        return Ok((
            rust.map_or_else(|| root.join(RUST_OUT), Path::to_owned),
            header.map_or_else(|| root.join(HEADER_OUT), Path::to_owned),
        ));
    }
    match (rust, header) {
        (Some(r), Some(h)) => Ok((r.to_owned(), h.to_owned())),
        _ => Err(format!(
            "results of plant {} need --rust <path> and --header <path> (the default paths \
             {RUST_OUT} and {HEADER_OUT} are the car's)",
            plants(baked).join(", ")
        )),
    }
}

/// `path` with `.tmp` appended: the temporary file it is written through.
pub fn temp_path(path: &Path) -> PathBuf {
    crate::output_file::temp_path(path)
}

/// Whether the pair `rust`, `header` is not as a finished bake leaves it: a temporary
/// file of either exists (see the module docs, "Writing the pair"; [`recover`] repairs
/// it).
pub fn pending(rust: &Path, header: &Path) -> bool {
    [rust, header]
        .iter()
        .any(|p| temp_path(p).symlink_metadata().is_ok())
}

/// What [`recover`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Recovery {
    /// No temporary file: nothing to do.
    Clean,
    /// A bake killed between its renames was completed (`H.tmp` renamed to `H`).
    Completed,
    /// Temporary files of a bake killed before its first rename were removed (the old
    /// pair stands).
    Discarded,
}

/// The first line of every file a bake writes: the Rust module's and the header's.
const GENERATED: [&str; 2] = [
    "// generated by `tuner bake ",
    "/* generated by `tuner bake ",
];

/// Refuses a temporary file `tmp` that a bake did not write: anything but a regular
/// file whose content is a prefix of a generated file's first line, or starts with it
/// (a bake killed while writing leaves such a file; a file of the user's at that path
/// is left alone and named).
fn check_ours(tmp: &Path) -> Result<(), String> {
    if GENERATED
        .iter()
        .any(|g| crate::output_file::has_signature(tmp, g.as_bytes()))
    {
        return Ok(());
    }
    Err(format!(
        "{}: exists and is not a temporary file of `tuner bake` (it is left alone): move it \
         away, or write the pair elsewhere",
        tmp.display()
    ))
}

/// Refuses outputs of a bake before any work: the Rust module and the header must each
/// be a regular file or absent ([`crate::output_file::check_output`]: not a directory,
/// device, FIFO or link), must not be the same file, and must not be one of the result
/// files read (`inputs`).
pub fn check_outputs(inputs: &[PathBuf], rust: &Path, header: &Path) -> Result<(), String> {
    use crate::output_file::{check_not_input, check_output, same_file};
    check_output("--rust", rust)?;
    check_output("--header", header)?;
    if rust == header || same_file(rust, header) {
        return Err(format!(
            "the Rust module and the header would both be {}",
            rust.display()
        ));
    }
    let inputs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    check_not_input("--rust", rust, &inputs)?;
    check_not_input("--header", header, &inputs)?;
    for path in [rust, header] {
        let tmp = temp_path(path);
        check_output("the temporary file", &tmp)?;
        check_not_input("the temporary file", &tmp, &inputs)?;
    }
    Ok(())
}

/// Repairs the pair `rust`, `header` after a bake that was killed (module docs,
/// "Writing the pair"): `H.tmp` without `R.tmp` is completed, any other temporary file
/// removed. A temporary file that a bake did not write is refused, never removed.
pub fn recover(rust: &Path, header: &Path) -> Result<Recovery, String> {
    let (rt, ht) = (temp_path(rust), temp_path(header));
    let exists = |p: &Path| p.symlink_metadata().is_ok();
    let io = |p: &Path, e: std::io::Error| format!("{}: {e}", p.display());
    for tmp in [&rt, &ht] {
        if exists(tmp) {
            check_ours(tmp)?;
        }
    }
    match (exists(&rt), exists(&ht)) {
        (false, false) => Ok(Recovery::Clean),
        (false, true) => {
            std::fs::rename(&ht, header).map_err(|e| io(&ht, e))?;
            sync_dir(header)?;
            Ok(Recovery::Completed)
        }
        (r, h) => {
            if r {
                std::fs::remove_file(&rt).map_err(|e| io(&rt, e))?;
            }
            if h {
                std::fs::remove_file(&ht).map_err(|e| io(&ht, e))?;
            }
            Ok(Recovery::Discarded)
        }
    }
}

/// Flushes the folder of `path` (so that a rename in it is on disk).
fn sync_dir(path: &Path) -> Result<(), String> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    std::fs::File::open(dir)
        .and_then(|f| f.sync_all())
        .map_err(|e| format!("{}: {e}", dir.display()))
}

/// Writes `text` to `path.tmp` and flushes it to disk, with kill points halfway and
/// after.
fn write_temp(path: &Path, text: &str) -> Result<(), String> {
    use std::io::Write as _;
    let tmp = temp_path(path);
    let io = |e: std::io::Error| format!("{}: {e}", tmp.display());
    // Created new: `recover` has removed (or refused) whatever was there.
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(io)?;
    let (first, second) = text.as_bytes().split_at(text.len() / 2);
    f.write_all(first).map_err(io)?;
    crate::kill::kill_point(&|| format!("bake: halfway through writing {}", tmp.display()));
    f.write_all(second).map_err(io)?;
    f.sync_all().map_err(io)?;
    crate::kill::kill_point(&|| format!("bake: after writing {}", tmp.display()));
    Ok(())
}

/// Writes the Rust module and the C header of `baked` to `rust` and `header` as a
/// pair (module docs, "Writing the pair": first repairing what a killed bake left,
/// then both temporary files, then the renames), creating their folders.
pub fn write(baked: &[Baked], rust: &Path, header: &Path) -> Result<(), String> {
    let (rust_text, header_text) = generate(baked);
    check_outputs(&[], rust, header)?;
    for path in [rust, header] {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
    }
    recover(rust, header)?;
    write_temp(rust, &rust_text)?;
    write_temp(header, &header_text)?;
    std::fs::rename(temp_path(rust), rust).map_err(|e| format!("{}: {e}", rust.display()))?;
    sync_dir(rust)?;
    crate::kill::kill_point(&|| "bake: between the two renames".to_owned());
    std::fs::rename(temp_path(header), header).map_err(|e| format!("{}: {e}", header.display()))?;
    sync_dir(header)?;
    crate::kill::kill_point(&|| "bake: after both renames".to_owned());
    Ok(())
}

/// Bakes `paths` into the Rust module and the C header, written to `rust` and `header`.
pub fn bake(paths: &[PathBuf], rust: &Path, header: &Path) -> Result<Vec<Baked>, String> {
    let baked = load(paths)?;
    write(&baked, rust, header)?;
    Ok(baked)
}
