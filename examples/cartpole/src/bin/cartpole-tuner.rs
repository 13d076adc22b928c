//! `tuner` for the cart-pole: `cargo run -p cartpole --bin cartpole-tuner -- search --scenario cartpole-swingup --out r.json`.
fn main() -> std::process::ExitCode {
    tuner::cli::main(cartpole::registry())
}
