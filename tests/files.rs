//! Every field of a scenario file and of a result file, wrong in each way that
//! matters — missing, of the wrong type, out of range, NaN, next to an unknown key —
//! gets an error that names the field (or, for a field that may be left out, is
//! accepted).

use host_sim::scenario::{ModelSettings, Scenario, BUILTIN};
use mpc_core::Model;
use tuner::result::SearchResult;

/// A path into a document: keys and indices.
#[derive(Clone, Debug)]
enum Seg {
    Key(String),
    Index(usize),
}

fn name(path: &[Seg]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            Seg::Key(k) if s.is_empty() => s.push_str(k),
            Seg::Key(k) => {
                s.push('.');
                s.push_str(k);
            }
            Seg::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// The last key of a path (what an error message must mention).
fn last_key(path: &[Seg]) -> String {
    path.iter()
        .rev()
        .find_map(|s| match s {
            Seg::Key(k) => Some(k.clone()),
            Seg::Index(_) => None,
        })
        .unwrap_or_default()
}

// ---- scenario files (TOML) ----

fn toml_leaves(v: &toml::Value, path: &mut Vec<Seg>, out: &mut Vec<Vec<Seg>>) {
    match v {
        toml::Value::Table(t) => {
            for (k, x) in t {
                path.push(Seg::Key(k.clone()));
                toml_leaves(x, path, out);
                path.pop();
            }
        }
        toml::Value::Array(a) if a.iter().any(|x| x.is_table() || x.is_array()) => {
            for (i, x) in a.iter().enumerate() {
                path.push(Seg::Index(i));
                toml_leaves(x, path, out);
                path.pop();
            }
        }
        _ => out.push(path.clone()),
    }
}

fn toml_at<'a>(v: &'a mut toml::Value, path: &[Seg]) -> Option<&'a mut toml::Value> {
    let mut cur = v;
    for seg in path {
        cur = match seg {
            Seg::Key(k) => cur.get_mut(k.as_str())?,
            Seg::Index(i) => cur.get_mut(*i)?,
        };
    }
    Some(cur)
}

/// Fields a scenario file may leave out.
const SCENARIO_OPTIONAL: [&str; 17] = [
    "description",
    "paper_weights",
    "friction",
    "std",
    "min",
    "max",
    "warm_start",
    "collision",
    "plan_indexing",
    "cars",
    "dt",
    "acc_min",
    "acc_max",
    "steer_max",
    "lane_width",
    "collision_dx",
    "collision_dy",
];

/// The keys of a scenario file's `[model]` table, each with the paper's value (as in
/// `Model::paper`).
const MODEL_KEYS: [(&str, f64); 7] = [
    ("dt", 0.1),
    ("acc_min", -8.0),
    ("acc_max", 4.0),
    ("steer_max", 4.0),
    ("lane_width", 0.1),
    ("collision_dx", 0.08),
    ("collision_dy", 0.15),
];

/// A built-in scenario's document with a `[model]` table holding `values`.
fn with_model(text: &str, values: &[(&str, f64)]) -> toml::Value {
    let mut doc: toml::Value = toml::from_str(text).expect("built-in parses");
    let table: toml::Table = values
        .iter()
        .map(|(k, v)| ((*k).to_owned(), toml::Value::Float(*v)))
        .collect();
    doc.as_table_mut()
        .expect("a table")
        .insert("model".into(), toml::Value::Table(table));
    doc
}

/// The scenario a document describes, or its error.
fn parse(doc: &toml::Value) -> Result<Scenario, host_sim::scenario::Error> {
    Scenario::from_toml(&toml::to_string(doc).expect("serializes"))
}

fn check_scenario(
    doc: &toml::Value,
    path: &[Seg],
    what: &str,
    value: Option<toml::Value>,
) -> Result<(), String> {
    let mut d = doc.clone();
    let field = name(path);
    let key = last_key(path);
    match (value, path.split_last()) {
        (Some(v), _) => *toml_at(&mut d, path).ok_or("path")? = v,
        (None, Some((Seg::Key(k), parent))) => {
            if let Some(t) = toml_at(&mut d, parent).and_then(|p| p.as_table_mut()) {
                t.remove(k);
            }
        }
        (None, _) => return Ok(()),
    }
    let text = toml::to_string(&d).map_err(|e| e.to_string())?;
    match Scenario::from_toml(&text) {
        Ok(_) if what == "missing" && SCENARIO_OPTIONAL.contains(&key.as_str()) => Ok(()),
        Ok(_) if what == "huge" && matches!(key.as_str(), "max" | "description" | "name") => Ok(()),
        Ok(_) if what == "tiny" && matches!(key.as_str(), "min" | "description" | "name") => Ok(()),
        Ok(_) => Err(format!("{field} {what}: accepted")),
        Err(e) => {
            let msg = e.to_string();
            if msg.contains(&key) || e.field.contains(&key) {
                Ok(())
            } else {
                Err(format!("{field} {what}: the error does not name it: {msg}"))
            }
        }
    }
}

/// Every leaf of `doc` whose path starts with `under` (all for an empty `under`), wrong
/// in every way, and an unknown key in every table on those paths; the failures are
/// pushed to `failures`, the number of cases checked is returned.
fn check_every_field(
    name_: &str,
    doc: &toml::Value,
    under: &str,
    failures: &mut Vec<String>,
) -> usize {
    let mut checked = 0;
    {
        let mut leaves = Vec::new();
        toml_leaves(doc, &mut Vec::new(), &mut leaves);
        leaves.retain(|p| name(p).starts_with(under));
        for path in &leaves {
            let mut d = doc.clone();
            let Some(v) = toml_at(&mut d, path).cloned() else {
                continue;
            };
            let mut cases: Vec<(&str, Option<toml::Value>)> = vec![("missing", None)];
            // A wrong type: a table where a value is, a number where a string is.
            cases.push((
                "wrong type",
                Some(if v.is_str() {
                    toml::Value::Integer(3)
                } else {
                    toml::Value::String("oops".into())
                }),
            ));
            if v.is_float() || v.is_integer() || v.is_array() {
                let nan = if v.is_array() {
                    toml::Value::Array(vec![toml::Value::Float(f64::NAN); 2])
                } else {
                    toml::Value::Float(f64::NAN)
                };
                cases.push(("NaN", Some(nan)));
            }
            if v.is_float() || v.is_integer() {
                cases.push(("huge", Some(toml::Value::Float(1e9))));
                cases.push(("tiny", Some(toml::Value::Float(-1e9))));
            }
            for (what, value) in cases {
                checked += 1;
                if let Err(e) = check_scenario(doc, path, what, value) {
                    failures.push(format!("{name_}: {e}"));
                }
            }
        }
        // An unknown key in every table.
        let mut tables = if under.is_empty() {
            vec![Vec::new()]
        } else {
            Vec::new()
        };
        for p in &leaves {
            for n in 1..p.len() {
                tables.push(p[..n].to_vec());
            }
        }
        for t in tables {
            let mut d = doc.clone();
            let Some(tab) = toml_at(&mut d, &t).and_then(|x| x.as_table_mut()) else {
                continue;
            };
            tab.insert("bogus_key".into(), toml::Value::Integer(1));
            checked += 1;
            let text = toml::to_string(&d).unwrap_or_default();
            match Scenario::from_toml(&text) {
                Err(e) if e.to_string().contains("bogus_key") => {}
                Err(e) => failures.push(format!("{name_}: unknown key in `{}`: {e}", name(&t))),
                Ok(_) => failures.push(format!("{name_}: unknown key in `{}` accepted", name(&t))),
            }
        }
    }
    checked
}

#[test]
fn every_scenario_field_wrong_in_every_way_is_named() {
    let mut failures = Vec::new();
    let mut checked = 0;
    for (name_, text) in BUILTIN {
        let doc: toml::Value = toml::from_str(text).expect("built-in parses");
        checked += check_every_field(name_, &doc, "", &mut failures);
    }
    assert!(checked > 300, "checked {checked} cases");
    assert!(
        failures.is_empty(),
        "{} of {checked} cases:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

// ---- result files (JSON) ----

fn json_leaves(v: &serde_json::Value, path: &mut Vec<Seg>, out: &mut Vec<Vec<Seg>>) {
    match v {
        serde_json::Value::Object(m) => {
            for (k, x) in m {
                path.push(Seg::Key(k.clone()));
                json_leaves(x, path, out);
                path.pop();
            }
        }
        serde_json::Value::Array(a) if a.iter().any(|x| x.is_object() || x.is_array()) => {
            // The first entry stands for all (evaluations, starts).
            if let Some(x) = a.first() {
                path.push(Seg::Index(0));
                json_leaves(x, path, out);
                path.pop();
            }
        }
        _ => out.push(path.clone()),
    }
}

fn json_at<'a>(v: &'a mut serde_json::Value, path: &[Seg]) -> Option<&'a mut serde_json::Value> {
    let mut cur = v;
    for seg in path {
        cur = match seg {
            Seg::Key(k) => cur.get_mut(k.as_str())?,
            Seg::Index(i) => cur.get_mut(*i)?,
        };
    }
    Some(cur)
}

#[test]
fn every_result_field_wrong_in_every_way_is_named() {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/results/replanning.json"
    ))
    .expect("shipped result");
    let doc: serde_json::Value = serde_json::from_str(&text).expect("json");
    assert!(SearchResult::parse(&text).is_ok());
    let mut leaves = Vec::new();
    json_leaves(&doc, &mut Vec::new(), &mut leaves);
    let mut failures = Vec::new();
    let mut checked = 0;
    for path in &leaves {
        let key = last_key(path);
        let field = name(path);
        let mut d = doc.clone();
        let Some(v) = json_at(&mut d, path).cloned() else {
            continue;
        };
        let mut cases: Vec<(&str, Option<serde_json::Value>)> = vec![("missing", None)];
        cases.push((
            "wrong type",
            Some(if v.is_string() {
                serde_json::json!(3)
            } else {
                serde_json::json!("oops")
            }),
        ));
        if v.is_number() || v.is_array() {
            // JSON has no NaN: `null` is what a NaN becomes when written.
            cases.push(("NaN (null)", Some(serde_json::Value::Null)));
            cases.push(("huge", Some(serde_json::json!(1e300))));
        }
        for (what, value) in cases {
            let mut d = doc.clone();
            match (&value, path.split_last()) {
                (Some(v), _) => {
                    if let Some(slot) = json_at(&mut d, path) {
                        *slot = v.clone();
                    }
                }
                (None, Some((Seg::Key(k), parent))) => {
                    if let Some(o) = json_at(&mut d, parent).and_then(|p| p.as_object_mut()) {
                        o.remove(k);
                    }
                }
                (None, _) => continue,
            }
            checked += 1;
            let optional = what == "missing" && key == "git_commit";
            let harmless =
                what == "huge" && matches!(key.as_str(), "seed" | "budget" | "crate_version");
            match SearchResult::parse(&serde_json::to_string(&d).unwrap_or_default()) {
                Ok(_) if optional || harmless => {}
                Ok(_) => failures.push(format!("{field} {what}: accepted")),
                Err((f, m)) if f.contains(&key) || m.contains(&key) => {}
                Err((f, m)) => failures.push(format!("{field} {what}: names `{f}`: {m}")),
            }
        }
        // An unknown key beside it.
        if let Some((_, parent)) = path.split_last() {
            let mut d = doc.clone();
            if let Some(o) = json_at(&mut d, parent).and_then(|p| p.as_object_mut()) {
                o.insert("bogus_key".into(), serde_json::json!(1));
                checked += 1;
                match SearchResult::parse(&serde_json::to_string(&d).unwrap_or_default()) {
                    Err((f, m)) if f.contains("bogus_key") || m.contains("bogus_key") => {}
                    Err((f, m)) => failures.push(format!("unknown key beside {field}: `{f}`: {m}")),
                    Ok(_) => failures.push(format!("unknown key beside {field}: accepted")),
                }
            }
        }
    }
    assert!(checked > 80, "checked {checked}");
    assert!(
        failures.is_empty(),
        "{} of {checked} cases:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

// ---- the `[model]` table of a scenario file ----

#[test]
fn every_model_field_wrong_in_every_way_is_named() {
    let mut failures = Vec::new();
    let mut checked = 0;
    for (name_, text) in BUILTIN {
        let doc = with_model(text, &MODEL_KEYS);
        checked += check_every_field(name_, &doc, "model", &mut failures);
    }
    // Per key and scenario: missing, wrong type, NaN, huge, tiny, and an unknown key
    // in its table.
    assert_eq!(checked, 3 * 7 * 6, "checked {checked} cases");
    assert!(
        failures.is_empty(),
        "{} of {checked} cases:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

/// The `[model]` fields of a scenario in the order of [`MODEL_KEYS`].
fn model_values(m: &ModelSettings) -> [f64; 7] {
    [
        m.dt,
        m.acc_min,
        m.acc_max,
        m.steer_max,
        m.lane_width,
        m.collision_dx,
        m.collision_dy,
    ]
}

#[test]
fn a_missing_model_key_takes_the_papers_value() {
    let paper = Model::paper(1.0);
    let paper_f32 = [
        paper.dt,
        paper.acc_min,
        paper.acc_max,
        paper.steer_max,
        paper.lane_width,
        paper.collision_dx,
        paper.collision_dy,
    ];
    // The table's defaults are the paper's model, bit for bit once in f32.
    for ((key, value), p) in MODEL_KEYS.iter().zip(paper_f32) {
        assert_eq!((*value as f32).to_bits(), p.to_bits(), "{key}");
    }
    assert_eq!(
        model_values(&ModelSettings::PAPER),
        MODEL_KEYS.map(|(_, v)| v)
    );
    // Other values for every key (each still valid), then one key left out at a time.
    let other: Vec<(&str, f64)> = MODEL_KEYS.iter().map(|(k, v)| (*k, v * 0.5)).collect();
    let (_, text) = BUILTIN[0];
    for i in 0..other.len() {
        let mut values = other.clone();
        values.remove(i);
        let sc = parse(&with_model(text, &values)).expect("valid");
        let got = model_values(&sc.model);
        for (k, (key, v)) in other.iter().enumerate() {
            let want = if k == i { MODEL_KEYS[k].1 } else { *v };
            assert_eq!(got[k], want, "{key} with `{}` left out", other[i].0);
        }
    }
    // No table at all: the paper's model, and a built-in's car model is Model::paper.
    for (name_, text) in BUILTIN {
        let sc = Scenario::from_toml(text).expect("built-in");
        assert_eq!(sc.model, ModelSettings::PAPER, "{name_}");
        let mut want = Model::paper(sc.v_target as f32);
        want.friction = sc.robot.friction as f32;
        assert_eq!(sc.car_model(), want, "{name_}");
    }
}

#[test]
fn model_keys_at_the_papers_values_are_left_out_of_the_file_and_others_kept() {
    for (name_, text) in BUILTIN {
        let plain = Scenario::from_toml(text).expect("built-in");
        // Stated explicitly, the paper's values read as the same scenario and write the
        // same file (so `host-sim show` does not change).
        let explicit = parse(&with_model(text, &MODEL_KEYS)).expect("valid");
        assert_eq!(explicit, plain, "{name_}");
        assert_eq!(explicit.to_toml(), plain.to_toml(), "{name_}");
        assert!(!plain.to_toml().contains("[model]"), "{name_}");
        // One other value: only that key is written, and it reads back.
        let mut values = MODEL_KEYS.to_vec();
        values[4] = ("lane_width", 0.12);
        let wide = parse(&with_model(text, &values)).expect("valid");
        let out = wide.to_toml();
        assert!(
            out.contains("[model]\nlane_width = 0.12\n"),
            "{name_}: {out}"
        );
        for (key, _) in MODEL_KEYS.iter().filter(|(k, _)| *k != "lane_width") {
            assert!(
                !out.contains(&format!("{key} =")),
                "{name_}: {key} in {out}"
            );
        }
        assert_eq!(Scenario::from_toml(&out).expect("parses back"), wide);
        assert_eq!(wide.car_model().lane_width, 0.12f32);
    }
}

#[test]
fn model_keys_out_of_range_or_of_the_wrong_type_get_an_error_naming_them() {
    let (_, text) = BUILTIN[0];
    let nan = f64::NAN;
    let cases: [(&str, f64, &str); 25] = [
        ("dt", 0.0, "must be between 0.0001 and 1, got 0"),
        ("dt", -0.1, "must be between 0.0001 and 1, got -0.1"),
        ("dt", 1.5, "must be between 0.0001 and 1, got 1.5"),
        ("dt", 1e-300, "must be between 0.0001 and 1, got 1e-300"),
        ("dt", nan, "must be finite, got NaN"),
        ("dt", f64::INFINITY, "must be finite, got inf"),
        ("acc_min", 0.0, "must be below 0 and at least -100, got 0"),
        ("acc_min", 2.0, "must be below 0 and at least -100, got 2"),
        (
            "acc_min",
            -101.0,
            "must be below 0 and at least -100, got -101",
        ),
        ("acc_min", nan, "must be finite, got NaN"),
        ("acc_max", 0.0, "must be above 0 and at most 100, got 0"),
        ("acc_max", -4.0, "must be above 0 and at most 100, got -4"),
        ("acc_max", 1e3, "must be above 0 and at most 100, got 1000"),
        ("acc_max", nan, "must be finite, got NaN"),
        ("steer_max", 0.0, "must be above 0 and at most 100, got 0"),
        ("steer_max", -4.0, "must be above 0 and at most 100, got -4"),
        ("steer_max", nan, "must be finite, got NaN"),
        ("lane_width", 0.0, "must be above 0 and at most 10, got 0"),
        ("lane_width", 11.0, "must be above 0 and at most 10, got 11"),
        ("lane_width", nan, "must be finite, got NaN"),
        ("collision_dx", 0.0, "must be above 0 and at most 10, got 0"),
        ("collision_dx", nan, "must be finite, got NaN"),
        (
            "collision_dy",
            -0.15,
            "must be above 0 and at most 10, got -0.15",
        ),
        (
            "collision_dy",
            20.0,
            "must be above 0 and at most 10, got 20",
        ),
        ("collision_dy", nan, "must be finite, got NaN"),
    ];
    for (key, value, problem) in cases {
        let e = parse(&with_model(text, &[(key, value)])).expect_err(key);
        assert_eq!(e.field, format!("model.{key}"), "{key} = {value}");
        assert_eq!(
            e.to_string(),
            format!("field `model.{key}`: {problem}"),
            "{key} = {value}"
        );
    }
    // acc_min must be below acc_max: their signs see to it.
    let e = parse(&with_model(text, &[("acc_min", 5.0), ("acc_max", 4.0)])).expect_err("acc");
    assert_eq!(e.field, "model.acc_min");
    // Of the wrong type, or next to an unknown key.
    for (key, _) in MODEL_KEYS {
        let mut doc = with_model(text, &[]);
        doc.get_mut("model")
            .and_then(|m| m.as_table_mut())
            .expect("table")
            .insert(key.into(), toml::Value::String("fast".into()));
        let e = parse(&doc).expect_err(key);
        assert_eq!(e.field, format!("model.{key}"), "{e}");
    }
    let mut doc = with_model(text, &MODEL_KEYS);
    doc.get_mut("model")
        .and_then(|m| m.as_table_mut())
        .expect("table")
        .insert("wheelbase".into(), toml::Value::Float(2.5));
    let e = parse(&doc).expect_err("unknown key");
    assert!(e.to_string().contains("wheelbase"), "{e}");
    assert!(e.field.starts_with("model"), "{e}");
    // `[model]` must be a table.
    let mut doc = with_model(text, &[]);
    *doc.get_mut("model").expect("model") = toml::Value::Float(0.1);
    assert_eq!(parse(&doc).expect_err("not a table").field, "model");
}
