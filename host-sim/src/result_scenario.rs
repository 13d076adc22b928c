//! The scenario a tuner result file was tuned on, for every program that reads result
//! files (`tuner bake`, `host-sim run --weights result.json`, `scripts/ship.sh`).
//!
//! A result file written by this version embeds its scenario (the key `scenario_toml`:
//! the scenario's canonical TOML, [`Task::to_toml`], the text the search's journal
//! pins), so it works from any folder, after it is moved, and after the scenario file it
//! was tuned on is edited or deleted. [`resolve`] parses the embedded copy; when the
//! scenario as recorded (`settings.scenario`: a built-in name, or a file path as it
//! was typed) still loads and is not the same scenario any more, it says so in a
//! warning and keeps the embedded copy, on which the result was tuned. An older result
//! file, without the embedded copy, loads its scenario through the recorded name or
//! path, as before; when that fails, the error names the result file and the path.

use crate::task::{Registry, Task};
use std::path::Path;
use std::sync::Arc;

/// The scenario of a result file, and what [`resolve`] noticed on the way.
#[derive(Clone, Debug)]
pub struct ResultScenario {
    /// The scenario the result was tuned on.
    pub task: Arc<dyn Task>,
    /// Whether it came from the copy embedded in the result file (else from the
    /// recorded name or path: an older result file).
    pub embedded: bool,
    /// Warnings for standard error: the scenario at the recorded name or path differs
    /// from the embedded copy (or no longer loads).
    pub warnings: Vec<String>,
}

/// The scenario of the result file `result` (named in messages), whose `scenario` key
/// is `name`, whose `settings.scenario` is `recorded` and whose embedded copy (the key
/// `scenario_toml`) is `embedded`, loaded through `registry`. See the module docs.
pub fn resolve(
    registry: &Registry,
    result: &Path,
    name: &str,
    recorded: &str,
    embedded: Option<&str>,
) -> Result<ResultScenario, String> {
    let file = result.display();
    let Some(text) = embedded else {
        let task = registry.load(recorded).map_err(|e| {
            format!(
                "{file}: its scenario {recorded:?} cannot be loaded: {e} (the result file does \
                 not embed its scenario, it is older than that: run it where the path is \
                 valid, or re-run the search to have a self-contained result)"
            )
        })?;
        return Ok(ResultScenario {
            task,
            embedded: false,
            warnings: Vec::new(),
        });
    };
    let task = registry
        .parse(text)
        .map_err(|e| format!("{file}: field `scenario_toml` (the embedded scenario): {e}"))?;
    if task.name() != name {
        return Err(format!(
            "{file}: field `scenario_toml`: the embedded scenario is {:?}, but the result's \
             `scenario` is {name:?}",
            task.name()
        ));
    }
    let mut warnings = Vec::new();
    let builtin = registry.builtin_names().contains(&recorded);
    if builtin || Path::new(recorded).is_file() {
        let what = if builtin {
            format!("the built-in scenario {recorded}")
        } else {
            format!("the scenario file {recorded}")
        };
        match registry.load(recorded) {
            Ok(now) if now.to_toml() == task.to_toml() => {}
            Ok(_) => warnings.push(format!(
                "{what} differs from the copy embedded in {file}: using the embedded copy \
                 (the result was tuned on it)"
            )),
            Err(e) => warnings.push(format!(
                "{what} cannot be loaded ({}): using the copy embedded in {file}",
                one_line(&e.to_string())
            )),
        }
    }
    Ok(ResultScenario {
        task,
        embedded: true,
        warnings,
    })
}

/// A message of several lines (a TOML error with its excerpt) as one: its first line
/// and its last.
fn one_line(message: &str) -> String {
    let mut lines = message.lines().map(str::trim).filter(|l| !l.is_empty());
    let first = lines.next().unwrap_or_default();
    match lines.next_back() {
        Some(last) => format!("{first}: {last}"),
        None => first.to_owned(),
    }
}

/// What [`resolve`] needs of a tuner result file: its `scenario` (the name),
/// `settings.scenario` (as the tuner was given it) and `scenario_toml` (the embedded
/// copy, if any), read from the JSON at `path` without the rest of its checks.
pub fn read_keys(path: &Path) -> Result<(String, String, Option<String>), String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let v: serde_json::Value =
        serde_json::from_str(&text).map_err(|e| format!("{} is not JSON: {e}", path.display()))?;
    let text_at = |p: &str| v.pointer(p).and_then(|s| s.as_str()).map(str::to_owned);
    let missing = |field: &str| {
        format!(
            "{}: field `{field}`: missing or not a string (not a tuner result file)",
            path.display()
        )
    };
    let name = text_at("/scenario").ok_or_else(|| missing("scenario"))?;
    let recorded = text_at("/settings/scenario").ok_or_else(|| missing("settings.scenario"))?;
    let embedded = match v.get("scenario_toml") {
        None | Some(serde_json::Value::Null) => None,
        Some(t) => Some(
            t.as_str()
                .map(str::to_owned)
                .ok_or_else(|| missing("scenario_toml"))?,
        ),
    };
    Ok((name, recorded, embedded))
}
