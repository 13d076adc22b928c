//! The checkpoint journal of a search: its format (v2, and the old v1), its checksums,
//! and reading, checking and describing its records. [`crate::search::Search`] writes
//! it and replays it on resume.
//!
//! # The checkpoint journal (format v2)
//!
//! `<out>.checkpoint` is UTF-8 text, one record per line, each line ending in `\n`:
//!
//! ```text
//! ocd-mpc tuner journal v2 fnv1a64=<16 hex digits> <header JSON>
//! fnv1a64=<16 hex digits> <generation 1 JSON>
//! fnv1a64=<16 hex digits> <generation 2 JSON>
//! ...
//! ```
//!
//! The 16 lowercase hex digits are [`fnv1a64`] of the JSON after the space (exactly the
//! bytes up to the newline). The **header** is written once, whole, atomically
//! ([`write_atomically`]) when the search starts; it pins everything the fitness depends
//! on: `format` ([`JOURNAL_FORMAT`]), `settings` (every [`Settings`] field, including
//! the scenario as given, the math and the seed), `optimizer` (the method: `cmaes` or
//! `random`), `scenario` (`name`, `toml`: the scenario's canonical text, [`Task::to_toml`],
//! which is the same for the same scenario however its file is written, and `fnv1a64`: that
//! text's checksum), `plant`, `feature_names`, `starts`, `baseline` (the true weights,
//! normalized, and their fitness), `provenance` (the crate version, the git commit,
//! the seed), `eigensolver` ([`cmaes::EIGENSOLVER`]: the eigendecomposition CMA-ES's
//! candidates depend on; a CMA-ES journal without it, written by a build with the tuner's
//! own Jacobi solver, is refused on resume naming the field) and `covariance_update`
//! ([`cmaes::COVARIANCE_UPDATE`]; a CMA-ES journal without it, written by a build whose
//! CMA-ES had no active update, is refused the same way). Each **generation record** is `{"generation": k, "evaluations":
//! [{"weights": [...], "fitness": f}, ...], "optimizer_fnv1a64": "<16 hex digits>"}`: its
//! evaluations in order (a non-finite fitness as the string `"NaN"` or `"inf"`) and the
//! checksum of the optimizer's state after it ([`Cmaes::state_digest`]; for random
//! search, FNV-1a of the generator's words; for a portfolio, `settings.strategy` other
//! than `single`, FNV-1a of the portfolio's JSON, [`Portfolio::state_digest`]), and, in
//! a timed search (`--time`, `--plot`), `"seconds"`: the wall time since the search
//! started, which a resumed search carries on from. A record is appended (then
//! `fsync`ed) after each generation, so the cost of a checkpoint is one line, whatever
//! the history's length.
//!
//! **Resuming** ([`Search::resume_with_problem`]) builds the search afresh from the
//! settings (this build samples the starts and evaluates the baseline) and checks the
//! header against it: other settings are refused naming each setting that differs, an
//! edited scenario naming the first fields of its TOML that differ (`robot.friction` is
//! 0.2 in the checkpoint, 0.25 now), a different crate version, starts or baseline
//! (the same bits, or the program changed) naming the field. It then **replays** each
//! record: the optimizer proposes the generation's candidates, which must be the
//! record's weights bit for bit, in the number the population and the budget give, and
//! is told the record's fitness values (each from 0 to 1e9, or NaN or +∞); its state after
//! must have the recorded checksum. So nothing in the file is taken on trust: no
//! population, generator state or count comes from it, and a journal larger than any of
//! its settings could write is refused before it is read. A last line that is
//! incomplete (no newline: a torn write) or fails its checksum is **dropped with a
//! warning** ([`Search::warnings`]) and cut off before the next append; a damaged line
//! with lines after it is an error naming the line and the record, as is any field that
//! fails the checks above.
//!
//! An **old-format checkpoint** (v1: a line `ocd-mpc tuner checkpoint v1 fnv1a64=…`, then
//! the whole result and optimizer as one JSON document) of a random search still
//! resumes (one of CMA-ES is refused naming `result.method`: the builds that wrote v1
//! decomposed with the Jacobi solver): its evaluations
//! are replayed the same way, its stored optimizer state and best must be the ones they
//! lead to (else the differing field is named), and on the first append it is rewritten
//! as a journal. It records no scenario, so only its starts and baseline pin it (a
//! warning says so).
//!
//! The command line holds an [`OutputLock`] on `<out>.lock` while a search runs, so two
//! searches never write the same checkpoint.
//!
//! [`write_atomically`]: crate::output_file::write_atomically
//! [`Task::to_toml`]: host_sim::task::Task::to_toml
//! [`Cmaes::state_digest`]: crate::cmaes::Cmaes::state_digest
//! [`Portfolio::state_digest`]: crate::portfolio::Portfolio::state_digest
//! [`Search::resume_with_problem`]: crate::search::Search::resume_with_problem
//! [`Search::warnings`]: crate::search::Search::warnings
//! [`OutputLock`]: crate::output_file::OutputLock

use crate::cmaes;
use crate::fnv::fnv1a64;
use crate::optimizer::Optimizer;
use crate::result::{Baseline, Provenance, SearchResult};
use crate::settings::{Error, Method, Settings};
use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};

/// An old-format checkpoint (format v1, one JSON document): the result so far and the
/// optimizer. Read only, and resumed by replaying its evaluations.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct CheckpointV1 {
    pub(crate) format: String,
    pub(crate) result: SearchResult,
    pub(crate) optimizer: Optimizer,
}

/// The first line of an old-format checkpoint starts with this.
pub(crate) const CHECKPOINT_FORMAT_V1: &str = "ocd-mpc tuner checkpoint v1";

/// The format of a checkpoint journal: its first line starts with this and a space
/// (see the module docs).
pub const JOURNAL_FORMAT: &str = "ocd-mpc tuner journal v2";

/// The scenario a journal pins: its canonical TOML ([`Task::to_toml`]) and the
/// checksum of that text.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct PinnedScenario {
    pub(crate) name: String,
    pub(crate) fnv1a64: String,
    pub(crate) toml: String,
}

/// The first record of a journal: everything the fitness depends on.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Header {
    pub(crate) format: String,
    pub(crate) settings: Settings,
    pub(crate) optimizer: Method,
    pub(crate) scenario: PinnedScenario,
    pub(crate) plant: String,
    pub(crate) feature_names: Vec<String>,
    pub(crate) starts: Vec<Vec<f32>>,
    pub(crate) baseline: Baseline,
    pub(crate) provenance: Provenance,
    /// [`cmaes::EIGENSOLVER`] of the build that started the search (absent in journals
    /// written before the tuner used nalgebra's eigensolver).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) eigensolver: Option<String>,
    /// [`cmaes::COVARIANCE_UPDATE`] of the build that started the search (absent in
    /// journals written before CMA-ES had the active update).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) covariance_update: Option<String>,
}

/// A part of CMA-ES a checkpoint's candidates depend on, as a journal header records it.
pub(crate) struct CmaesPart {
    /// This build's value of the header field.
    pub(crate) ours: &'static str,
    /// What the part does to the covariance ("decomposed", "adapted").
    pub(crate) verb: &'static str,
    /// What builds that wrote no such field had.
    pub(crate) older: &'static str,
    /// What this build's value is.
    pub(crate) ours_is: &'static str,
}

/// The eigendecomposition ([`cmaes::EIGENSOLVER`]); every v1 checkpoint predates it.
pub(crate) const EIGENSOLVER: CmaesPart = CmaesPart {
    ours: cmaes::EIGENSOLVER,
    verb: "decomposed",
    older: "the tuner's own cyclic Jacobi solver (an older build)",
    ours_is: "nalgebra's SymmetricEigen",
};

/// The covariance update ([`cmaes::COVARIANCE_UPDATE`]).
pub(crate) const COVARIANCE_UPDATE: CmaesPart = CmaesPart {
    ours: cmaes::COVARIANCE_UPDATE,
    verb: "adapted",
    older: "the positive rank-one and rank-μ updates only (an older build)",
    ours_is: "pycma's default active update",
};

/// One generation's record.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct Record {
    pub(crate) generation: usize,
    pub(crate) evaluations: Vec<RecordEvaluation>,
    pub(crate) optimizer_fnv1a64: String,
    /// The wall-clock seconds since the search started, after this generation (written
    /// only by a timed search: `--time` or `--plot`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub(crate) seconds: Option<f64>,
}

/// One evaluation in a record: as in a result file, but a non-finite fitness (a
/// diverged rollout) is the string `"NaN"` or `"inf"`, so that it round-trips.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RecordEvaluation {
    pub(crate) weights: Vec<f64>,
    #[serde(with = "fitness_repr")]
    pub(crate) fitness: f64,
}

/// A fitness as a JSON number, or `"NaN"`, `"inf"`, `"-inf"`.
pub(crate) mod fitness_repr {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    #[derive(Serialize, Deserialize)]
    #[serde(untagged)]
    enum Repr {
        Number(f64),
        Word(String),
    }

    pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
        let r = if x.is_finite() {
            Repr::Number(*x)
        } else if x.is_nan() {
            Repr::Word("NaN".into())
        } else if *x > 0.0 {
            Repr::Word("inf".into())
        } else {
            Repr::Word("-inf".into())
        };
        r.serialize(s)
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
        match Repr::deserialize(d)? {
            Repr::Number(x) => Ok(x),
            Repr::Word(w) => match w.as_str() {
                "NaN" => Ok(f64::NAN),
                "inf" => Ok(f64::INFINITY),
                "-inf" => Ok(f64::NEG_INFINITY),
                _ => Err(serde::de::Error::custom(format!(
                    "expected a number, \"NaN\" or \"inf\", got {w:?}"
                ))),
            },
        }
    }
}

/// A journal line: `<tag>fnv1a64=<16 hex digits> <json>` (the tag is the format and a
/// space for the header, empty for a record), newline-terminated.
pub(crate) fn journal_line(tag: &str, json: &str) -> String {
    format!("{tag}fnv1a64={:016x} {json}\n", fnv1a64(json.as_bytes()))
}

/// The JSON of a journal line (without its newline) whose tag and checksum are right.
pub(crate) fn verified_line<'a>(tag: &str, line: &'a str) -> Result<&'a str, String> {
    let rest = line
        .strip_prefix(tag)
        .and_then(|r| r.strip_prefix("fnv1a64="))
        .ok_or_else(|| format!("it does not start with {:?}", format!("{tag}fnv1a64=")))?;
    let (sum, json) = rest
        .split_once(' ')
        .filter(|(sum, _)| sum.len() == 16)
        .ok_or("no 16-digit checksum")?;
    let sum = u64::from_str_radix(sum, 16).map_err(|_| "an unreadable checksum".to_owned())?;
    if fnv1a64(json.as_bytes()) != sum {
        return Err("its checksum does not match (torn or corrupted)".into());
    }
    Ok(json)
}

/// Parses `json` as a `T`, naming the field at fault.
pub(crate) fn parse_json<T: serde::de::DeserializeOwned>(json: &str) -> Result<T, String> {
    let mut de = serde_json::Deserializer::from_str(json);
    serde_path_to_error::deserialize(&mut de).map_err(|e| {
        let path = e.path().to_string();
        if path == "." || path.is_empty() {
            e.inner().to_string()
        } else {
            format!("field `{path}`: {}", e.inner())
        }
    })
}

/// A value for a message: compact JSON, shortened past 60 characters.
pub(crate) fn show(v: &serde_json::Value) -> String {
    let s = match v {
        serde_json::Value::String(s) => format!("{s:?}"),
        v => v.to_string(),
    };
    if s.chars().count() > 60 {
        format!("{}…", s.chars().take(60).collect::<String>())
    } else {
        s
    }
}

/// The fields where `a` and `b` differ, by dotted path (array entries as `[i]`), each
/// with both values; in key order.
pub(crate) fn differences(
    a: &serde_json::Value,
    b: &serde_json::Value,
) -> Vec<(String, String, String)> {
    fn walk(
        a: &serde_json::Value,
        b: &serde_json::Value,
        path: &str,
        out: &mut Vec<(String, String, String)>,
    ) {
        use serde_json::Value;
        let join = |k: &str| {
            if path.is_empty() {
                k.to_owned()
            } else {
                format!("{path}.{k}")
            }
        };
        match (a, b) {
            (Value::Object(x), Value::Object(y)) => {
                let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
                for k in keys {
                    match (x.get(k), y.get(k)) {
                        (Some(p), Some(q)) => walk(p, q, &join(k), out),
                        (Some(p), None) => out.push((join(k), show(p), "absent".into())),
                        (None, Some(q)) => out.push((join(k), "absent".into(), show(q))),
                        (None, None) => {}
                    }
                }
            }
            (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
                for (i, (p, q)) in x.iter().zip(y).enumerate() {
                    walk(p, q, &format!("{path}[{i}]"), out);
                }
            }
            _ if a != b => out.push((path.to_owned(), show(a), show(b))),
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk(a, b, "", &mut out);
    out
}

/// `field `x` is A in the checkpoint, B <now>` for the first difference, and how many
/// more there are.
pub(crate) fn describe(diffs: &[(String, String, String)], now: &str) -> String {
    let mut s = diffs
        .iter()
        .take(3)
        .map(|(f, a, b)| format!("`{f}` is {a} in the checkpoint, {b} {now}"))
        .collect::<Vec<_>>()
        .join("; ");
    if diffs.len() > 3 {
        s += &format!(" (and {} more)", diffs.len() - 3);
    }
    s
}

/// Why `checkpoint`'s settings are not `now`, naming each setting that differs.
pub(crate) fn settings_difference(checkpoint: &Settings, now: &Settings) -> Option<String> {
    if checkpoint == now {
        return None;
    }
    let (a, b) = (
        serde_json::to_value(checkpoint).unwrap_or_default(),
        serde_json::to_value(now).unwrap_or_default(),
    );
    let diffs = differences(&a, &b);
    Some(format!(
        "it belongs to a search with other settings: {}",
        if diffs.is_empty() {
            "they differ".to_owned()
        } else {
            describe(&diffs, "now")
        }
    ))
}

/// Why the scenario `checkpoint` (canonical TOML) is not `now`, field by field.
pub(crate) fn scenario_difference(checkpoint: &str, now: &str) -> Option<String> {
    if checkpoint == now {
        return None;
    }
    let value = |t: &str| {
        toml::from_str::<toml::Value>(t)
            .ok()
            .and_then(|v| serde_json::to_value(v).ok())
    };
    let diffs = match (value(checkpoint), value(now)) {
        (Some(a), Some(b)) => differences(&a, &b),
        _ => Vec::new(),
    };
    Some(if diffs.is_empty() {
        "the scenario file changed since the checkpoint was written".to_owned()
    } else {
        format!(
            "the scenario changed since the checkpoint was written: field {}",
            describe(&diffs, "in the scenario now")
        )
    })
}

/// The largest checkpoint a search of `settings` with `features` weights can write: a
/// larger file is refused before it is read (a hand-edited file must not exhaust
/// memory).
pub(crate) fn size_bound(settings: &Settings, features: usize, state: usize) -> u64 {
    let per_evaluation = 64 + 32 * features as u64;
    (16u64 << 20)
        + settings.budget as u64 * (per_evaluation + 64)
        + settings.inits as u64 * (16 + 32 * state as u64)
}

/// A checkpoint journal read and checked (see the module docs), before its records are
/// replayed.
pub(crate) struct Journal {
    pub(crate) header: Header,
    /// Each record, with its line number (from 1).
    pub(crate) records: Vec<(usize, Record)>,
    /// The length of the journal's intact part (without a dropped torn last record).
    pub(crate) valid_len: u64,
    pub(crate) warnings: Vec<String>,
}

/// What a checkpoint file holds.
pub(crate) enum CheckpointFile {
    Journal(Box<Journal>),
    V1(Box<CheckpointV1>),
}

/// Reads the checkpoint at `path` (no larger than `bound` bytes): a journal — its
/// header and every intact record; a torn or corrupt last line is dropped with a
/// warning, a damaged line before it is an error naming it — or an old-format
/// checkpoint.
pub(crate) fn read_checkpoint_file(path: &Path, bound: u64) -> Result<CheckpointFile, Error> {
    let fail = |m: String| Error::Checkpoint(path.to_owned(), m);
    let len = std::fs::metadata(path)
        .map_err(|e| Error::Io(path.to_owned(), e))?
        .len();
    if len > bound {
        return Err(fail(format!(
            "damaged or not a checkpoint of this search: {len} bytes, more than any checkpoint \
             of its settings ({bound})"
        )));
    }
    let bytes = std::fs::read(path).map_err(|e| Error::Io(path.to_owned(), e))?;
    if bytes.starts_with(CHECKPOINT_FORMAT_V1.as_bytes()) {
        return read_v1(&bytes).map(CheckpointFile::V1).map_err(fail);
    }
    // Complete lines end with '\n'; what follows the last one is a torn record.
    let mut lines: Vec<(usize, &[u8])> = Vec::new();
    let mut start = 0;
    for (i, b) in bytes.iter().enumerate() {
        if *b == b'\n' {
            lines.push((start, &bytes[start..i]));
            start = i + 1;
        }
    }
    let tail = &bytes[start..];
    fn text(b: &[u8]) -> Result<&str, String> {
        std::str::from_utf8(b).map_err(|_| "it is not UTF-8".to_owned())
    }
    let Some(&(_, first)) = lines.first() else {
        return Err(fail(
            "damaged or not a checkpoint: no complete first line".into(),
        ));
    };
    let header_tag = format!("{JOURNAL_FORMAT} ");
    let header: Header = text(first)
        .and_then(|l| verified_line(&header_tag, l))
        .and_then(parse_json)
        .map_err(|m| {
            fail(format!(
                "damaged or not a checkpoint: line 1 (the header): {m}"
            ))
        })?;
    if header.format != JOURNAL_FORMAT {
        return Err(fail(format!(
            "line 1 (the header): field `format`: {:?}, expected {JOURNAL_FORMAT:?}",
            header.format
        )));
    }
    let mut journal = Journal {
        header,
        records: Vec::new(),
        valid_len: (first.len() + 1) as u64,
        warnings: Vec::new(),
    };
    let last = lines.len() - 1;
    for (i, &(offset, line)) in lines.iter().enumerate().skip(1) {
        let number = i + 1;
        match text(line).and_then(|l| verified_line("", l)) {
            Ok(json) => {
                let record: Record = parse_json(json)
                    .map_err(|m| fail(format!("line {number} (record {i}): {m}")))?;
                journal.records.push((number, record));
                journal.valid_len = (offset + line.len() + 1) as u64;
            }
            Err(m) if i == last && tail.is_empty() => {
                journal.warnings.push(format!(
                    "checkpoint {}: its last line ({number}, record {i}) is damaged ({m}): \
                     dropped, that generation is evaluated again",
                    path.display()
                ));
            }
            Err(m) => {
                return Err(fail(format!(
                    "line {number} (record {i}) is damaged ({m}), and records follow it: \
                     delete the checkpoint or pass --force to start afresh"
                )));
            }
        }
    }
    if !tail.is_empty() {
        journal.warnings.push(format!(
            "checkpoint {}: its last line ({}, record {}) is incomplete ({} bytes without a \
             newline, a torn write): dropped, that generation is evaluated again",
            path.display(),
            lines.len() + 1,
            lines.len(),
            tail.len()
        ));
    }
    Ok(CheckpointFile::Journal(Box::new(journal)))
}

/// Parses an old-format checkpoint (its header line and checksum, then the JSON).
pub(crate) fn read_v1(bytes: &[u8]) -> Result<Box<CheckpointV1>, String> {
    let text = std::str::from_utf8(bytes).map_err(|_| "damaged: not UTF-8".to_owned())?;
    let (header, rest) = text
        .split_once('\n')
        .ok_or("damaged or not a checkpoint: no header line")?;
    let sum = header
        .strip_prefix(CHECKPOINT_FORMAT_V1)
        .and_then(|h| h.trim().strip_prefix("fnv1a64="))
        .ok_or("damaged: an unreadable first line")?;
    let sum = u64::from_str_radix(sum, 16).map_err(|_| "damaged: unreadable checksum")?;
    let json = rest.strip_suffix('\n').unwrap_or(rest);
    if fnv1a64(json.as_bytes()) != sum {
        return Err("damaged: the checksum does not match (truncated or corrupted); delete it to start over".into());
    }
    let cp: CheckpointV1 = parse_json(json).map_err(|m| format!("damaged: {m}"))?;
    if cp.format != CHECKPOINT_FORMAT_V1 {
        return Err(format!("field `format`: unknown format {:?}", cp.format));
    }
    Ok(Box::new(cp))
}

/// The checkpoint file of a result file: `<out>.checkpoint`.
pub fn checkpoint_path(out: &Path) -> PathBuf {
    let mut s = out.as_os_str().to_owned();
    s.push(".checkpoint");
    PathBuf::from(s)
}

/// A record's field is wrong: `field `<name>`: <why>`.
pub(crate) fn field(name: &str, why: impl fmt::Display) -> String {
    format!("field `{name}`: {why}")
}

/// Whether two weight vectors are the same bits.
pub(crate) fn same_bits(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
}

/// Checks a recorded fitness: a true cost is a number from 0 (below 1e9), or NaN or
/// +∞ for a rollout that diverged.
pub(crate) fn check_fitness(f: f64) -> Result<(), String> {
    if f.is_nan() || f == f64::INFINITY || (f.is_finite() && (0.0..1e9).contains(&f)) {
        Ok(())
    } else {
        Err(format!(
            "{f} is not a cost (a number from 0 to 1e9, or NaN or inf)"
        ))
    }
}

/// What a journal's header and an old checkpoint both pin, for `Search::check_pins`.
pub(crate) struct Pins<'a> {
    pub(crate) method: Method,
    pub(crate) plant: &'a str,
    pub(crate) feature_names: &'a [String],
    pub(crate) starts: &'a [Vec<f32>],
    pub(crate) baseline: &'a Baseline,
    pub(crate) provenance: &'a Provenance,
}
