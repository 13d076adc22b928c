//! `host-sim`: run the paper's driving scenarios (or your own) with the mpc-core
//! controller and see what happens.

use std::process::ExitCode;

fn main() -> ExitCode {
    host_sim::cli::main(host_sim::Registry::car())
}
