//! The one output shim: every line the firmware prints goes through here, as text over
//! semihosting or, with the `defmt` feature, as defmt frames over semihosting (decoded
//! on the host by `defmt-print`). The rest of the program never names either.
//!
//! The text lines are what `check.sh` and `report.sh` read:
//!
//! ```text
//! trace <scenario> outcome <outcome> math <math> horizon <K> lanes <L> agents <N> steps <S>
//! counter check: <expected> instructions counted as <counted>
//! step <i> t <t> control <acc bits> <steer bits> acc <acc> steer <steer> instructions <n> <ok|MISMATCH host ...>
//! instructions per step: median <n> max <n>
//! stack high-water: step <bytes> bytes program <bytes> bytes
//! result: <matching> of <S> controls bit-identical
//! ```
//!
//! When the counter check disagrees by more than 1 % (QEMU run without
//! `-icount shift=0`), a line `counter check: FAILED ...` follows the counter check, the
//! step lines have no `instructions <n>` and the summary's first line is
//! `instructions per step: not valid (the counter check failed)`; the controls are
//! still checked and the exit status still says whether they all matched.
//!
//! A plant program (feature `plant`) prints the same lines but the header and the steps,
//! which name its sizes and its control entries (`<u_i bits>` for each control entry,
//! then each entry's name and decimal value):
//!
//! ```text
//! trace <scenario> plant <plant> math <math> horizon <K> states <NX> controls <NU> features <F> steps <S>
//! step <i> t <t> control <u_1 bits> ... <name_1> <u_1> ... instructions <n> <ok|MISMATCH host ...>
//! ```

#[cfg(not(feature = "plant"))]
use mpc_core::Control;
use mpc_core::Error;

/// What one step did, for its output line.
#[cfg(not(feature = "plant"))]
#[derive(Clone, Copy, Debug)]
pub struct StepLine {
    /// The step's index in the trace.
    pub index: usize,
    /// The time step.
    pub t: u32,
    /// The firmware's control.
    pub control: Control,
    /// The firmware planner's error, if it refused.
    pub fault: Option<Error>,
    /// The control the host recorded.
    pub host: Control,
    /// The host planner's error, if it refused.
    pub host_fault: Option<Error>,
    /// Instructions the step took; `None` when the counter check failed (the counts
    /// would be made up, and are not printed).
    pub instructions: Option<u64>,
    /// Whether control and fault equal the host's bit for bit.
    pub matches: bool,
}

/// What one step of a generic plant did, for its output line.
#[cfg(feature = "plant")]
#[derive(Clone, Copy, Debug)]
pub struct PlantStepLine<'a> {
    /// The step's index in the trace.
    pub index: usize,
    /// The time step.
    pub t: u32,
    /// The control entries' names.
    pub names: &'a [&'a str],
    /// The firmware's control.
    pub control: &'a [f32],
    /// The firmware planner's error, if it refused.
    pub fault: Option<Error>,
    /// The control the host recorded.
    pub host: &'a [f32],
    /// The host planner's error, if it refused.
    pub host_fault: Option<Error>,
    /// Instructions the step took; `None` when the counter check failed (the counts
    /// would be made up, and are not printed).
    pub instructions: Option<u64>,
    /// Whether control and fault equal the host's bit for bit.
    pub matches: bool,
}

/// The sizes of a generic plant's trace, for the header line.
#[cfg(feature = "plant")]
#[derive(Clone, Copy, Debug)]
pub struct PlantHeader<'a> {
    /// The scenario.
    pub scenario: &'a str,
    /// The plant.
    pub plant: &'a str,
    /// The math.
    pub math: &'a str,
    /// The horizon `K`.
    pub horizon: usize,
    /// State entries.
    pub states: usize,
    /// Control entries.
    pub controls: usize,
    /// Features.
    pub features: usize,
    /// Recorded steps.
    pub steps: usize,
}

/// What ended the program early.
#[derive(Clone, Copy, Debug)]
pub enum Fatal<'a> {
    /// A panic.
    Panic(&'a core::panic::PanicInfo<'a>),
    /// A hard fault, at this program counter.
    HardFault {
        /// Where the fault happened.
        pc: u32,
    },
    /// The core peripherals were taken before `main`.
    PeripheralsTaken,
}

/// The line after a failed counter check.
const INVALID: &str = "counter check: FAILED, off by more than 1 %: instruction counts are not \
     valid (QEMU without `-icount shift=0`?), none are printed";

/// The summary's first line when the counter check failed.
const NOT_VALID: &str = "instructions per step: not valid (the counter check failed)";

#[cfg(not(feature = "defmt"))]
mod imp {
    use super::Fatal;
    #[cfg(not(feature = "plant"))]
    use super::StepLine;
    #[cfg(feature = "plant")]
    use super::{PlantHeader, PlantStepLine};
    use core::fmt::Write as _;

    /// Formats one line into a buffer and writes it with one semihosting call.
    fn line(args: core::fmt::Arguments<'_>) {
        let mut buf: heapless::String<256> = heapless::String::new();
        // A line that does not fit is cut short, never lost, and still ends the line.
        let _ = buf.write_fmt(args);
        if buf.push('\n').is_err() {
            buf.pop();
            let _ = buf.push('\n');
        }
        cortex_m_semihosting::hprint!("{}", buf.as_str());
    }

    #[cfg(not(feature = "plant"))]
    pub fn header(
        scenario: &str,
        outcome: &str,
        math: &str,
        k: usize,
        l: usize,
        n: usize,
        steps: usize,
    ) {
        line(format_args!(
            "trace {scenario} outcome {outcome} math {math} horizon {k} lanes {l} agents {n} steps {steps}"
        ));
    }

    pub fn counter_check(expected: u64, counted: u64, valid: bool) {
        line(format_args!(
            "counter check: {expected} instructions counted as {counted}"
        ));
        if !valid {
            line(format_args!("{}", super::INVALID));
        }
    }

    /// ` instructions <n>`, or nothing when the counts are not valid.
    struct Count(Option<u64>);

    impl core::fmt::Display for Count {
        fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
            match self.0 {
                Some(n) => write!(f, " instructions {n}"),
                None => Ok(()),
            }
        }
    }

    #[cfg(not(feature = "plant"))]
    pub fn step(s: &StepLine) {
        let verdict = if s.matches { "ok" } else { "MISMATCH" };
        line(format_args!(
            "step {} t {} control {:08x} {:08x} acc {} steer {}{} {verdict}{}",
            s.index,
            s.t,
            s.control.acc.to_bits(),
            s.control.steer.to_bits(),
            Decimal(s.control.acc),
            Decimal(s.control.steer),
            Count(s.instructions),
            Mismatch(s),
        ));
    }

    /// A control in decimal, rounded to six places with integer arithmetic: the bits
    /// printed beside it are exact, and core's float formatting (Grisu and Dragon, about
    /// 20 KB of flash) stays out of the image.
    struct Decimal(f32);

    impl core::fmt::Display for Decimal {
        fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
            let x = self.0;
            if x.is_nan() {
                return f.write_str("NaN");
            }
            let sign = if x.is_sign_negative() { "-" } else { "" };
            let a = if x < 0.0 { -x } else { x };
            if a >= 1.0e12 {
                return write!(f, "{sign}inf");
            }
            let micro = (f64::from(a) * 1.0e6 + 0.5) as u64;
            write!(f, "{sign}{}.{:06}", micro / 1_000_000, micro % 1_000_000)
        }
    }

    #[cfg(feature = "plant")]
    pub fn plant_header(h: &PlantHeader<'_>) {
        line(format_args!(
            "trace {} plant {} math {} horizon {} states {} controls {} features {} steps {}",
            h.scenario, h.plant, h.math, h.horizon, h.states, h.controls, h.features, h.steps
        ));
    }

    #[cfg(feature = "plant")]
    pub fn plant_step(s: &PlantStepLine<'_>) {
        let verdict = if s.matches { "ok" } else { "MISMATCH" };
        line(format_args!(
            "step {} t {} control{}{}{} {verdict}{}",
            s.index,
            s.t,
            Bits(s.control),
            Named(s.names, s.control),
            Count(s.instructions),
            PlantMismatch(s),
        ));
    }

    /// Each value's bits, each after a space.
    #[cfg(feature = "plant")]
    struct Bits<'a>(&'a [f32]);

    #[cfg(feature = "plant")]
    impl core::fmt::Display for Bits<'_> {
        fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
            for x in self.0 {
                write!(f, " {:08x}", x.to_bits())?;
            }
            Ok(())
        }
    }

    /// Each value's name and decimal value, each pair after a space.
    #[cfg(feature = "plant")]
    struct Named<'a>(&'a [&'a str], &'a [f32]);

    #[cfg(feature = "plant")]
    impl core::fmt::Display for Named<'_> {
        fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
            for (name, x) in self.0.iter().zip(self.1) {
                write!(f, " {name} {}", Decimal(*x))?;
            }
            Ok(())
        }
    }

    /// The host's side of a generic plant's mismatch (nothing when the step matches).
    #[cfg(feature = "plant")]
    struct PlantMismatch<'a>(&'a PlantStepLine<'a>);

    #[cfg(feature = "plant")]
    impl core::fmt::Display for PlantMismatch<'_> {
        fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
            let s = self.0;
            if s.matches {
                return Ok(());
            }
            write!(
                f,
                " host{} fault {:?} host fault {:?}",
                Bits(s.host),
                s.fault,
                s.host_fault
            )
        }
    }

    /// The host's side of a mismatch (nothing when the step matches).
    #[cfg(not(feature = "plant"))]
    struct Mismatch<'a>(&'a StepLine);

    #[cfg(not(feature = "plant"))]
    impl core::fmt::Display for Mismatch<'_> {
        fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
            let s = self.0;
            if s.matches {
                return Ok(());
            }
            write!(
                f,
                " host {:08x} {:08x} fault {:?} host fault {:?}",
                s.host.acc.to_bits(),
                s.host.steer.to_bits(),
                s.fault,
                s.host_fault
            )
        }
    }

    pub fn summary(
        counts: Option<(u64, u64)>,
        step_stack: usize,
        program_stack: usize,
        matching: usize,
        steps: usize,
    ) {
        match counts {
            Some((median, max)) => line(format_args!(
                "instructions per step: median {median} max {max}"
            )),
            None => line(format_args!("{}", super::NOT_VALID)),
        }
        line(format_args!(
            "stack high-water: step {step_stack} bytes program {program_stack} bytes"
        ));
        line(format_args!(
            "result: {matching} of {steps} controls bit-identical"
        ));
    }

    pub fn fatal(what: Fatal<'_>) {
        // Standard error, so that a panic while a line is written cannot deadlock.
        match what {
            Fatal::Panic(info) => cortex_m_semihosting::heprintln!("fatal: {}", info),
            Fatal::HardFault { pc } => {
                cortex_m_semihosting::heprintln!("fatal: hard fault at pc {:#010x}", pc)
            }
            Fatal::PeripheralsTaken => {
                cortex_m_semihosting::heprintln!("fatal: the core peripherals are taken")
            }
        }
    }
}

#[cfg(feature = "defmt")]
mod imp {
    use super::Fatal;
    #[cfg(not(feature = "plant"))]
    use super::StepLine;
    #[cfg(feature = "plant")]
    use super::{PlantHeader, PlantStepLine};
    use defmt_semihosting as _;

    #[cfg(not(feature = "plant"))]
    pub fn header(
        scenario: &str,
        outcome: &str,
        math: &str,
        k: usize,
        l: usize,
        n: usize,
        steps: usize,
    ) {
        defmt::println!(
            "trace {=str} outcome {=str} math {=str} horizon {=usize} lanes {=usize} agents {=usize} steps {=usize}",
            scenario, outcome, math, k, l, n, steps
        );
    }

    pub fn counter_check(expected: u64, counted: u64, valid: bool) {
        defmt::println!(
            "counter check: {=u64} instructions counted as {=u64}",
            expected,
            counted
        );
        if !valid {
            defmt::println!("{=str}", super::INVALID);
        }
    }

    /// `instructions <n>`, or a note that the counts are not valid.
    struct Count(Option<u64>);

    impl defmt::Format for Count {
        fn format(&self, f: defmt::Formatter<'_>) {
            match self.0 {
                Some(n) => defmt::write!(f, "instructions {=u64}", n),
                None => defmt::write!(f, "instructions not valid"),
            }
        }
    }

    #[cfg(not(feature = "plant"))]
    pub fn step(s: &StepLine) {
        if s.matches {
            defmt::println!(
                "step {=usize} t {=u32} control {=u32:08x} {=u32:08x} acc {=f32} steer {=f32} {} ok",
                s.index, s.t, s.control.acc.to_bits(), s.control.steer.to_bits(), s.control.acc, s.control.steer, Count(s.instructions)
            );
        } else {
            defmt::println!(
                "step {=usize} t {=u32} control {=u32:08x} {=u32:08x} acc {=f32} steer {=f32} {} MISMATCH host {=u32:08x} {=u32:08x} fault {} host fault {}",
                s.index, s.t, s.control.acc.to_bits(), s.control.steer.to_bits(), s.control.acc, s.control.steer, Count(s.instructions),
                s.host.acc.to_bits(), s.host.steer.to_bits(), s.fault, s.host_fault
            );
        }
    }

    #[cfg(feature = "plant")]
    pub fn plant_header(h: &PlantHeader<'_>) {
        defmt::println!(
            "trace {=str} plant {=str} math {=str} horizon {=usize} states {=usize} controls {=usize} features {=usize} steps {=usize}",
            h.scenario, h.plant, h.math, h.horizon, h.states, h.controls, h.features, h.steps
        );
    }

    /// The control as bits: at most this many entries are printed.
    #[cfg(feature = "plant")]
    const MAX_CONTROLS: usize = 8;

    #[cfg(feature = "plant")]
    fn bits(xs: &[f32]) -> ([u32; MAX_CONTROLS], usize) {
        let mut out = [0; MAX_CONTROLS];
        let mut n = 0;
        for (o, x) in out.iter_mut().zip(xs) {
            *o = x.to_bits();
            n += 1;
        }
        (out, n)
    }

    #[cfg(feature = "plant")]
    pub fn plant_step(s: &PlantStepLine<'_>) {
        let (control, n) = bits(s.control);
        let control = control.get(..n).unwrap_or(&[]);
        if s.matches {
            defmt::println!(
                "step {=usize} t {=u32} control {=[?]:08x} {=[?]} {=[?]} {} ok",
                s.index,
                s.t,
                control,
                s.names,
                s.control,
                Count(s.instructions)
            );
        } else {
            let (host, m) = bits(s.host);
            let host = host.get(..m).unwrap_or(&[]);
            defmt::println!(
                "step {=usize} t {=u32} control {=[?]:08x} {=[?]} {=[?]} {} MISMATCH host {=[?]:08x} fault {} host fault {}",
                s.index, s.t, control, s.names, s.control, Count(s.instructions), host, s.fault, s.host_fault
            );
        }
    }

    pub fn summary(
        counts: Option<(u64, u64)>,
        step_stack: usize,
        program_stack: usize,
        matching: usize,
        steps: usize,
    ) {
        match counts {
            Some((median, max)) => defmt::println!(
                "instructions per step: median {=u64} max {=u64}",
                median,
                max
            ),
            None => defmt::println!("{=str}", super::NOT_VALID),
        }
        defmt::println!(
            "stack high-water: step {=usize} bytes program {=usize} bytes",
            step_stack,
            program_stack
        );
        defmt::println!(
            "result: {=usize} of {=usize} controls bit-identical",
            matching,
            steps
        );
    }

    /// Without the panic message: formatting it would link `core::fmt`, which the
    /// defmt build otherwise does without.
    pub fn fatal(what: Fatal<'_>) {
        match what {
            Fatal::Panic(info) => match info.location() {
                Some(at) => defmt::println!("fatal: panic at {=str}:{=u32}", at.file(), at.line()),
                None => defmt::println!("fatal: panic"),
            },
            Fatal::HardFault { pc } => defmt::println!("fatal: hard fault at pc {=u32:#010x}", pc),
            Fatal::PeripheralsTaken => defmt::println!("fatal: the core peripherals are taken"),
        }
    }
}

pub use imp::{counter_check, fatal, summary};
#[cfg(not(feature = "plant"))]
pub use imp::{header, step};
#[cfg(feature = "plant")]
pub use imp::{plant_header, plant_step};
