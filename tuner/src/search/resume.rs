//! Resuming a search from its journal: checking the header (or an old checkpoint)
//! against the search built afresh from the settings, and replaying every record.

use super::{Origin, Search};
use crate::fnv::fnv1a64;
use crate::journal::{
    check_fitness, describe, differences, field, read_checkpoint_file, same_bits,
    scenario_difference, settings_difference, size_bound, CheckpointFile, CheckpointV1, CmaesPart,
    Header, Pins, Record, RecordEvaluation, COVARIANCE_UPDATE, EIGENSOLVER,
};
use crate::portfolio::Strategy;
use crate::problem::{normalize, Problem};
use crate::result::Provenance;
use crate::settings::{Error, Method, Settings};
use host_sim::task::Registry;
use std::path::Path;

impl Search {
    /// Resumes a search of the paper's car from the checkpoint at `path`, which must
    /// belong to a search with exactly `settings`.
    pub fn resume(settings: Settings, path: &Path) -> Result<Self, Error> {
        Self::resume_with_registry(&Registry::car(), settings, path)
    }

    /// Resumes from the checkpoint at `path` a search whose scenario is loaded through
    /// `registry`.
    pub fn resume_with_registry(
        registry: &Registry,
        settings: Settings,
        path: &Path,
    ) -> Result<Self, Error> {
        settings.validate()?;
        let problem = Problem::with_registry(registry, &settings)?;
        Self::resume_with_problem(settings, problem, path)
    }

    /// Resumes from the checkpoint at `path` a search of `settings` on a prepared
    /// problem (which must be the problem of `settings`): a journal (see the module
    /// docs), or an old-format checkpoint (v1, one JSON document), whose evaluations are
    /// replayed the same way and whose stored optimizer must be the one they lead to.
    /// Every field is checked; the first wrong one is named in the error. Warnings (a
    /// dropped torn last record) are in [`Search::warnings`].
    pub fn resume_with_problem(
        settings: Settings,
        problem: Problem,
        path: &Path,
    ) -> Result<Self, Error> {
        settings.validate()?;
        let bound = size_bound(
            &settings,
            problem.num_features(),
            problem.starts.first().map_or(1, Vec::len),
        );
        let file = read_checkpoint_file(path, bound)?;
        let fail = |m: String| Error::Checkpoint(path.to_owned(), m);
        if let CheckpointFile::Journal(j) = &file {
            // The settings first: a checkpoint of other settings is named as such, before
            // the baseline is evaluated.
            if let Some(m) = settings_difference(&j.header.settings, &settings) {
                return Err(fail(m));
            }
        }
        if let CheckpointFile::V1(cp) = &file {
            if let Some(m) = settings_difference(&cp.result.settings, &settings) {
                return Err(fail(m));
            }
        }
        let mut s = Self::with_problem(settings, problem)?;
        match file {
            CheckpointFile::Journal(j) => {
                s.check_header(&j.header)
                    .map_err(|m| fail(format!("line 1 (the header): {m}")))?;
                for (k, (line, record)) in j.records.into_iter().enumerate() {
                    s.replay(k + 1, record)
                        .map_err(|m| fail(format!("line {line} (record {}): {m}", k + 1)))?;
                }
                s.origin = Some(Origin {
                    path: path.to_owned(),
                    valid_len: j.valid_len,
                    records: s.ends.len(),
                });
                s.warnings.extend(j.warnings);
            }
            CheckpointFile::V1(cp) => {
                s.resume_v1(*cp).map_err(fail)?;
                s.warnings.push(format!(
                    "checkpoint {}: an old-format checkpoint (v1), which does not record the \
                     scenario: its starts and the true weights' fitness match this scenario; it \
                     is rewritten as a journal",
                    path.display()
                ));
            }
        }
        Ok(s)
    }

    /// Checks the pinned fields common to a journal's header and an old checkpoint
    /// against this fresh search (its settings are already equal): the method, the plant
    /// and features, the starts, the baseline (recomputed by this build: the same bits,
    /// or the program or scenario changed), the provenance. `prefix` is the fields'
    /// path.
    fn check_pins(&mut self, prefix: &str, pins: Pins<'_>) -> Result<(), String> {
        let Pins {
            method,
            plant,
            feature_names,
            starts,
            baseline,
            provenance,
        } = pins;
        let r = &self.result;
        let f = |name: &str| format!("{prefix}{name}");
        if method != r.settings.method {
            return Err(field(
                &f(if prefix.is_empty() {
                    "optimizer"
                } else {
                    "method"
                }),
                format!(
                    "{} for a search with method {}",
                    method.name(),
                    r.settings.method.name()
                ),
            ));
        }
        if plant != r.plant || feature_names != r.feature_names {
            return Err(format!(
                "it belongs to plant {plant} with features {feature_names:?}, but the scenario is of plant {} with features {:?}",
                r.plant, r.feature_names
            ));
        }
        let same_starts = starts.len() == r.starts.len()
            && starts.iter().zip(&r.starts).all(|(a, b)| {
                a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
            });
        if !same_starts {
            return Err(field(
                &f("starts"),
                "the start states differ from the ones this build samples for the scenario",
            ));
        }
        if !same_bits(&baseline.weights, &r.baseline.weights) {
            return Err(field(
                &f("baseline.weights"),
                "not the scenario's true weights, normalized",
            ));
        }
        if baseline.fitness.to_bits() != r.baseline.fitness.to_bits() {
            return Err(field(
                &f("baseline.fitness"),
                format!(
                    "the true weights' fitness is {} in the checkpoint, but this build computes {}: \
                     the program or the scenario changed",
                    baseline.fitness, r.baseline.fitness
                ),
            ));
        }
        let now = Provenance::now(r.settings.seed);
        if provenance.crate_version != now.crate_version {
            return Err(field(
                &f("provenance.crate_version"),
                format!(
                    "written by tuner {}, this is tuner {}",
                    provenance.crate_version, now.crate_version
                ),
            ));
        }
        if provenance.seed != r.settings.seed {
            return Err(field(&f("provenance.seed"), "not the settings' seed"));
        }
        if provenance.git_commit != now.git_commit {
            self.warnings.push(format!(
                "the checkpoint was written by a build of commit {}, this is {}; its true \
                 weights' fitness is the same bits",
                provenance.git_commit.as_deref().unwrap_or("unknown"),
                now.git_commit.as_deref().unwrap_or("unknown")
            ));
        }
        // The result keeps the provenance of the search's start.
        self.result.provenance = provenance.clone();
        Ok(())
    }

    /// Whether this search's candidates come from CMA-ES (the method, or a portfolio of
    /// CMA-ES runs), and so depend on [`cmaes::EIGENSOLVER`] and [`cmaes::COVARIANCE_UPDATE`].
    fn uses_cmaes(&self) -> bool {
        let s = &self.result.settings;
        s.method == Method::Cmaes || s.strategy != Strategy::Single
    }

    /// Refuses to continue a CMA-ES search whose checkpoint was written (`written_with`,
    /// the value of its field `name`; `None`: an older build, which wrote none) with
    /// another `part` of CMA-ES than this build's: its candidates after the first
    /// generation cannot be proposed again bit for bit.
    fn check_cmaes_part(
        &self,
        name: &str,
        written_with: Option<&str>,
        part: &CmaesPart,
    ) -> Result<(), String> {
        if !self.uses_cmaes() || written_with == Some(part.ours) {
            return Ok(());
        }
        Err(field(
            name,
            format!(
                "the checkpoint's CMA-ES {} its covariance with {}, this build with {:?} \
                 ({}): its candidates after the first generation differ, so the search \
                 cannot be continued bit for bit; start it afresh with --force (a random \
                 search's checkpoint still resumes)",
                part.verb,
                written_with.map_or_else(|| part.older.to_owned(), |w| format!("{w:?}")),
                part.ours,
                part.ours_is,
            ),
        ))
    }

    /// Checks a journal's header against this fresh search of the same settings.
    fn check_header(&mut self, h: &Header) -> Result<(), String> {
        self.check_cmaes_part("eigensolver", h.eigensolver.as_deref(), &EIGENSOLVER)?;
        self.check_cmaes_part(
            "covariance_update",
            h.covariance_update.as_deref(),
            &COVARIANCE_UPDATE,
        )?;
        if h.scenario.fnv1a64 != format!("{:016x}", fnv1a64(h.scenario.toml.as_bytes())) {
            return Err(field(
                "scenario.fnv1a64",
                "not the checksum of `scenario.toml`",
            ));
        }
        if let Some(m) = scenario_difference(&h.scenario.toml, &self.scenario_toml) {
            return Err(m);
        }
        if h.scenario.name != self.result.scenario {
            return Err(field(
                "scenario.name",
                format!(
                    "{:?}, the scenario is {:?}",
                    h.scenario.name, self.result.scenario
                ),
            ));
        }
        self.check_pins(
            "",
            Pins {
                method: h.optimizer,
                plant: &h.plant,
                feature_names: &h.feature_names,
                starts: &h.starts,
                baseline: &h.baseline,
                provenance: &h.provenance,
            },
        )
    }

    /// Resumes an old-format checkpoint: checks its pins, replays its evaluations
    /// generation by generation, and compares its stored optimizer and best with the
    /// replayed ones.
    fn resume_v1(&mut self, cp: CheckpointV1) -> Result<(), String> {
        let r = cp.result;
        self.check_pins(
            "result.",
            Pins {
                method: r.method,
                plant: &r.plant,
                feature_names: &r.feature_names,
                starts: &r.starts,
                baseline: &r.baseline,
                provenance: &r.provenance,
            },
        )?;
        // Every v1 checkpoint was written before the eigensolver changed.
        self.check_cmaes_part("result.method", None, &EIGENSOLVER)?;
        if r.scenario != self.result.scenario {
            return Err(field(
                "result.scenario",
                format!(
                    "{:?}, the scenario is {:?}",
                    r.scenario, self.result.scenario
                ),
            ));
        }
        let budget = self.result.settings.budget;
        if r.evaluations.len() > budget {
            return Err(field(
                "result.evaluations",
                format!(
                    "{} evaluations, more than the budget of {budget}",
                    r.evaluations.len()
                ),
            ));
        }
        let mut done = 0;
        while done < r.evaluations.len() {
            let (raw, take) = self.propose();
            let chunk = &r.evaluations[done..r.evaluations.len().min(done + take)];
            if chunk.len() < take {
                return Err(field(
                    "result.evaluations",
                    format!(
                        "{} evaluations after the last whole generation, which has {take}",
                        chunk.len()
                    ),
                ));
            }
            let records: Vec<RecordEvaluation> = chunk
                .iter()
                .map(|e| RecordEvaluation {
                    weights: e.weights.clone(),
                    fitness: e.fitness,
                })
                .collect();
            self.absorb_recorded(raw, take, &records, &|i| {
                format!("result.evaluations[{}]", done + i)
            })?;
            done += take;
        }
        let stored = serde_json::to_value(&cp.optimizer).unwrap_or_default();
        let replayed = serde_json::to_value(&self.optimizer).unwrap_or_default();
        let diffs = differences(&stored, &replayed);
        if !diffs.is_empty() {
            let diffs: Vec<_> = diffs
                .into_iter()
                .map(|(f, a, b)| (format!("optimizer.{f}"), a, b))
                .collect();
            return Err(format!(
                "the optimizer's state is not the one its evaluations lead to: {}",
                describe(&diffs, "by replaying its evaluations")
            ));
        }
        if r.best != self.result.best {
            return Err(field("result.best", "not the best of its evaluations"));
        }
        Ok(())
    }

    /// Replays record `k` (from 1) of a journal: the optimizer proposes the generation's
    /// candidates, which must be the record's weights, bit for bit, and is told the
    /// record's fitness values; its state after must have the recorded checksum.
    fn replay(&mut self, k: usize, record: Record) -> Result<(), String> {
        if record.generation != k {
            return Err(field(
                "generation",
                format!("{}, where generation {k} was expected", record.generation),
            ));
        }
        if self.done() {
            return Err(format!(
                "a generation after the budget of {} evaluations is spent",
                self.result.settings.budget
            ));
        }
        let (raw, take) = self.propose();
        if record.evaluations.len() != take {
            return Err(field(
                "evaluations",
                format!(
                    "{} evaluations, but generation {k} has {take} (population {}, {} of the \
                     budget left)",
                    record.evaluations.len(),
                    raw.len(),
                    self.result.settings.budget - self.result.evaluations.len()
                ),
            ));
        }
        self.absorb_recorded(raw, take, &record.evaluations, &|i| {
            format!("evaluations[{i}]")
        })?;
        if let Some(t) = record.seconds {
            if !(t.is_finite() && t >= 0.0) {
                return Err(field("seconds", format!("{t} is not a number of seconds")));
            }
            self.seconds_before = t;
        }
        if let Some(last) = self.seconds.last_mut() {
            *last = record.seconds;
        }
        let digest = format!("{:016x}", self.digests.last().copied().unwrap_or_default());
        if record.optimizer_fnv1a64 != digest {
            return Err(field(
                "optimizer_fnv1a64",
                format!(
                    "{}, but the optimizer's state after replaying the generation has checksum \
                     {digest} (written by another program?)",
                    record.optimizer_fnv1a64
                ),
            ));
        }
        Ok(())
    }

    /// Checks recorded evaluations against the proposed candidates `raw` (the first
    /// `take` evaluated) and absorbs them; `name(i)` is evaluation `i`'s field path.
    fn absorb_recorded(
        &mut self,
        raw: Vec<Vec<f64>>,
        take: usize,
        recorded: &[RecordEvaluation],
        name: &dyn Fn(usize) -> String,
    ) -> Result<(), String> {
        let n = self.problem.num_features();
        let normalized: Vec<Vec<f64>> = raw[..take].iter().map(|w| normalize(w)).collect();
        for (i, (e, w)) in recorded.iter().zip(&normalized).enumerate() {
            if e.weights.len() != n {
                return Err(field(
                    &format!("{}.weights", name(i)),
                    format!("{} weights for {n} features", e.weights.len()),
                ));
            }
            if !same_bits(&e.weights, w) {
                return Err(field(
                    &format!("{}.weights", name(i)),
                    "not the candidate the optimizer proposes (bit for bit)",
                ));
            }
            check_fitness(e.fitness).map_err(|m| field(&format!("{}.fitness", name(i)), m))?;
        }
        let fitness = recorded.iter().map(|e| e.fitness).collect();
        self.absorb(&raw, normalized, fitness)
            .map_err(|e| e.to_string())
    }
}
