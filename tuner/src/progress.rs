//! Progress bars on standard error for the long commands (`tuner search`, `tuner
//! study`, `tuner reproduce`): drawn only when standard error is a terminal and `-q`
//! was not given, so piped or redirected output is exactly the same bytes with or
//! without them.

use std::io::IsTerminal as _;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// Whether to draw progress: standard error is a terminal and not `quiet`.
pub fn shown(quiet: bool) -> bool {
    !quiet && std::io::stderr().is_terminal()
}

/// A bar of `len` steps on standard error drawn with `template` (indicatif's syntax),
/// or a hidden one unless [`shown`]`(quiet)`.
pub fn bar(quiet: bool, len: usize, template: &str) -> indicatif::ProgressBar {
    if !shown(quiet) {
        return indicatif::ProgressBar::hidden();
    }
    let b = indicatif::ProgressBar::new(len as u64);
    if let Ok(style) = indicatif::ProgressStyle::with_template(template) {
        b.set_style(style);
    }
    b
}

/// Runs `work` with a bar of `len` steps whose position is `done()`, read a few times a
/// second on another thread (for work that reports through a counter); without a
/// terminal (or with `quiet`) just runs `work`.
pub fn polled<T>(
    quiet: bool,
    len: usize,
    template: &str,
    done: impl Fn() -> usize + Sync,
    work: impl FnOnce() -> T,
) -> T {
    if !shown(quiet) {
        return work();
    }
    let b = bar(quiet, len, template);
    b.enable_steady_tick(Duration::from_millis(200));
    let finished = AtomicBool::new(false);
    let out = std::thread::scope(|scope| {
        scope.spawn(|| {
            while !finished.load(Ordering::Relaxed) {
                b.set_position(done() as u64);
                std::thread::sleep(Duration::from_millis(100));
            }
        });
        let out = work();
        finished.store(true, Ordering::Relaxed);
        out
    });
    b.finish_and_clear();
    out
}
