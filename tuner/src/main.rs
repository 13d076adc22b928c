//! `tuner`: find the surrogate cost that makes MPC do best on the true cost (the
//! command line is [`tuner::cli`]; this binary knows the paper's car).

use std::process::ExitCode;

fn main() -> ExitCode {
    tuner::cli::main(host_sim::Registry::car())
}
