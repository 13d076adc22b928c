//! Kill points for the crash tests: [`KILL_AT_VAR`] makes the process kill itself with
//! SIGKILL at a chosen [`kill_point`], so that a kill lands deterministically in every
//! phase of a search's or a bake's writes.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::OnceLock;

/// The environment variable that makes the process kill itself with SIGKILL at its
/// `N`-th [`kill_point`] (counted from 1), for the crash tests: a kill then lands in a
/// chosen phase instead of wherever a timer happens to fall. Unset (or not a number), it
/// does nothing.
pub const KILL_AT_VAR: &str = "OCD_TUNER_KILL_AT";

/// A point where a crash test may kill the process: if [`KILL_AT_VAR`] is `N` and this is
/// the `N`-th call, prints `phase` to standard error and kills the process with SIGKILL
/// (no destructors, no flushing: as `kill -9` from outside). The points are before every
/// generation, halfway through every [`write_atomically`] (the journal's first write),
/// halfway through every record appended to the journal and, in the command line, after
/// the result is written and before the checkpoint is removed.
///
/// [`write_atomically`]: crate::output_file::write_atomically
pub fn kill_point(phase: &dyn Fn() -> String) {
    static TARGET: OnceLock<Option<usize>> = OnceLock::new();
    static COUNT: AtomicUsize = AtomicUsize::new(0);
    let target = TARGET.get_or_init(|| {
        std::env::var(KILL_AT_VAR)
            .ok()
            .and_then(|v| v.trim().parse().ok())
    });
    let Some(target) = *target else { return };
    let n = COUNT.fetch_add(1, Ordering::SeqCst) + 1;
    if n != target {
        return;
    }
    host_sim::stderrln!("{KILL_AT_VAR}: killed at point {n}: {}", phase());
    // `unsafe` is forbidden in this crate, so the signal comes from kill(1); the process
    // dies while it waits (or sleeps). Abort if the signal could not be sent.
    let _ = std::process::Command::new("kill")
        .args(["-KILL", &std::process::id().to_string()])
        .status();
    std::thread::sleep(std::time::Duration::from_secs(5));
    std::process::abort();
}
