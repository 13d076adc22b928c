//! The program of a generic plant (feature `plant`, which a plant's feature such as
//! `cartpole` turns on): replays a generic plant's trace (format version 2) exactly as
//! the car's program replays the car's.
//!
//! A plant's module (src/cartpole.rs) includes the constants `build.rs` generated from
//! the trace, builds its planner as a `static` and hands both to [`replay`]: for each
//! recorded step it runs the planner on the recorded state and time step with the
//! recorded weights, prints the control (bits and decimal) with the instructions the
//! step took, and at the end the median and largest instructions per step and the
//! stack's high-water marks; it exits with success only if every control and fault
//! equals the host's bit for bit. Only costs without context (`()`) can be replayed: the
//! trace holds none.

use crate::{exit, fail, instructions, median_and_max, output, stack};
use mpc_core::{Cost, DefaultMath, Error, Fault, Mpc, Plant, SVector, Vector};

/// A vector as a constant (`SVector::from` is not a const fn): what the generated
/// constants build `CONFIG`'s initializations and `WEIGHTS` with.
pub const fn vector<const N: usize>(entries: [f32; N]) -> SVector<f32, N> {
    SVector::from_array_storage(nalgebra::ArrayStorage([entries]))
}

/// The recorded steps of a generic plant's trace (the generated constants), as a plant
/// module passes them to [`replay`].
#[derive(Clone, Copy, Debug)]
pub struct Recorded<'a, const NX: usize, const NU: usize> {
    /// The trace's names and sizes, for the header line.
    pub header: output::PlantHeader<'a>,
    /// The control entries' names.
    pub control_names: &'a [&'a str],
    /// The time step of each step.
    pub times: &'a [u32],
    /// The state of each step.
    pub states: &'a [[f32; NX]],
    /// The host's control at each step.
    pub controls: &'a [[f32; NU]],
    /// The host planner's error at each step, if it refused.
    pub faults: &'a [Option<Error>],
}

/// Replays every recorded step through `planner` with `weights`, prints each control
/// and the summary, and exits: with success only if every control and fault equals the
/// host's bit for bit. `counts` holds one instruction count per step (as many as the
/// trace has steps).
pub fn replay<P, C, const K: usize, const NX: usize, const NU: usize>(
    planner: &mut Mpc<P, C, K, DefaultMath>,
    weights: &C::Features,
    trace: &Recorded<'_, NX, NU>,
    counts: &mut [u64],
) -> !
where
    P: Plant<f32, State = SVector<f32, NX>, Control = SVector<f32, NU>>,
    C: for<'c> Cost<f32, P, Context<'c> = ()>,
{
    let Some(core) = cortex_m::Peripherals::take() else {
        fail(output::Fatal::PeripheralsTaken);
    };
    let clock = instructions::Clock::start(core.SYST);
    output::plant_header(&trace.header);
    let (expected, counted) = instructions::check(&clock);
    let valid = instructions::valid(expected, counted);
    output::counter_check(expected, counted, valid);

    let steps = trace
        .times
        .iter()
        .zip(trace.states)
        .zip(trace.controls.iter().zip(trace.faults));
    let mut matching = 0;
    let mut total = 0;
    let mut program_stack = 0;
    let mut step_stack = 0;
    for ((index, ((t, state), (host, host_fault))), count) in
        steps.enumerate().zip(counts.iter_mut())
    {
        total += 1;
        let x = core::hint::black_box(SVector::from(*state));
        // What the last step's output used, then a fresh coat for this step.
        program_stack = program_stack.max(stack::high_water());
        let sp = stack::repaint_below_sp();
        let start = clock.ticks();
        let result = control_step(planner, &x, *t, weights);
        let end = clock.ticks();
        step_stack = step_stack.max(stack::used_below(sp));
        let result = core::hint::black_box(result);
        *count = instructions::instructions(end.saturating_sub(start));

        let (u, fault) = match result {
            Ok(u) => (u, None),
            Err(f) => (f.control, Some(f.error)),
        };
        let control: [f32; NU] = core::array::from_fn(|i| u.at(i));
        let matches = control
            .iter()
            .zip(host)
            .all(|(a, b)| a.to_bits() == b.to_bits())
            && fault == *host_fault;
        matching += usize::from(matches);
        output::plant_step(&output::PlantStepLine {
            index,
            t: *t,
            names: trace.control_names,
            control: &control,
            fault,
            host,
            host_fault: *host_fault,
            instructions: valid.then_some(*count),
            matches,
        });
    }

    // Hidden from the optimizer, which would otherwise unroll the sort for this length.
    let counts = median_and_max(core::hint::black_box(&mut counts[..total]));
    program_stack = program_stack.max(stack::high_water());
    let steps = trace.header.steps;
    output::summary(
        valid.then_some(counts),
        step_stack,
        program_stack,
        matching,
        steps,
    );
    exit(matching == steps && total == steps)
}

/// One control step: what a controller's periodic task runs. Never inlined, so that its
/// stack (measured below the caller's stack pointer) and its code (one symbol) are its
/// own.
#[inline(never)]
fn control_step<P, C, const K: usize>(
    planner: &mut Mpc<P, C, K, DefaultMath>,
    x: &P::State,
    t: u32,
    weights: &C::Features,
) -> Result<P::Control, Fault<P::Control>>
where
    P: Plant<f32>,
    C: for<'c> Cost<f32, P, Context<'c> = ()>,
{
    planner.plan(x, &(), t, weights)
}
