//! `host-sim` for the cart-pole: `cargo run -p cartpole --bin cartpole-sim -- run --scenario cartpole-swingup`.
fn main() -> std::process::ExitCode {
    host_sim::cli::main(cartpole::registry())
}
