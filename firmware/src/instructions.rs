//! Instructions counted with SysTick under QEMU.
//!
//! With `-icount shift=0` QEMU executes one instruction per nanosecond of virtual time,
//! and the netduinoplus2's SysTick on the core clock (168 MHz) advances 0.168 ticks per
//! instruction, repeatably to within a tick. [`Clock`] counts ticks with the 24-bit
//! counter and its wraps (the SysTick interrupt counts them); [`instructions`] converts.
//! Without `-icount` the counts follow QEMU's wall clock and mean little.

use core::sync::atomic::{AtomicU32, Ordering};
use cortex_m::peripheral::syst::SystClkSource;
use cortex_m::peripheral::{SCB, SYST};
use cortex_m_rt::exception;

/// The counter's reload value: the full 24 bits.
const RELOAD: u32 = 0x00ff_ffff;

/// How often the 24-bit counter has wrapped since [`Clock::start`].
static WRAPS: AtomicU32 = AtomicU32::new(0);

#[exception]
fn SysTick() {
    WRAPS.fetch_add(1, Ordering::Relaxed);
}

/// SysTick running from the core clock, counting its wraps. Owning the peripheral
/// keeps anything else from reconfiguring it.
pub struct Clock {
    _syst: SYST,
}

impl Clock {
    /// Starts SysTick on the core clock with the full 24-bit reload and its interrupt on.
    pub fn start(mut syst: SYST) -> Self {
        syst.disable_counter();
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(RELOAD);
        syst.clear_current();
        WRAPS.store(0, Ordering::Relaxed);
        syst.enable_interrupt();
        syst.enable_counter();
        // After clearing, the counter reads 0 until it has loaded the reload value; a
        // reading before that would count a wrap that has not happened.
        while SYST::get_current() == 0 {}
        Self { _syst: syst }
    }

    /// Ticks since an arbitrary point before the first call (only differences mean
    /// anything).
    pub fn ticks(&self) -> u64 {
        cortex_m::interrupt::free(|_| {
            let mut wraps = WRAPS.load(Ordering::Relaxed);
            let mut current = SYST::get_current();
            // A wrap that has happened but whose interrupt is still pending: the reading
            // may be from before or after it, so read again, after it for certain.
            if SCB::is_pendst_pending() {
                wraps = wraps.wrapping_add(1);
                current = SYST::get_current();
            }
            u64::from(wraps) * u64::from(RELOAD + 1) + u64::from(RELOAD - current)
        })
    }
}

/// The number of instructions `ticks` SysTick ticks stand for (0.168 ticks per
/// instruction, rounded to the nearest).
pub fn instructions(ticks: u64) -> u64 {
    (ticks * 125 + 10) / 21
}

/// Counts a loop of a known number of instructions: returns `(expected, counted)`.
///
/// The loop is two instructions per iteration (`subs`, `bne`); `expected` leaves out the
/// few instructions of reading the clock, which `counted` includes. Under
/// `-icount shift=0` the two agree to within a few instructions, which checks the
/// 0.168 ticks per instruction the conversion assumes.
pub fn check(clock: &Clock) -> (u64, u64) {
    const ITERATIONS: u32 = 100_000;
    let start = clock.ticks();
    // SAFETY: the loop only counts a register down to zero; it touches no memory and
    // no stack.
    unsafe {
        core::arch::asm!(
            "2:",
            "subs {n}, {n}, #1",
            "bne 2b",
            n = inout(reg) ITERATIONS => _,
            options(nomem, nostack),
        );
    }
    let end = clock.ticks();
    (
        2 * u64::from(ITERATIONS),
        instructions(end.saturating_sub(start)),
    )
}

/// Whether the counter check's `counted` agrees with `expected` to within 1 %: only
/// then do the ticks stand for instructions (QEMU with `-icount shift=0`). Without
/// `-icount` SysTick follows the host's wall clock and the counts are made up.
pub fn valid(expected: u64, counted: u64) -> bool {
    expected.abs_diff(counted) * 100 <= expected
}
