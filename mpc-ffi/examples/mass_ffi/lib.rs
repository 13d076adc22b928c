//! Bring your own plant to C: the point mass of `mpc_core::autodiff` behind a C interface
//! with prefix `ocd_mass`, made by [`mpc_ffi::plant_api!`] in a crate of its own, through
//! public APIs alone.
//!
//! Built as a static library (`libmass_ffi.a`), which a C program links with the header
//! `ocd_mass::HEADER` writes (committed as `mpc-ffi/tests/c/ocd_mass.h`) and
//! `mpc-ffi/include/ocd_mpc.h` for the status codes:
//!
//! ```text
//! cargo build -p mpc-ffi --example mass_ffi
//! cargo build -p mpc-ffi --example mass_ffi --release --target thumbv7em-none-eabihf --no-default-features
//! ```
//!
//! `tests/plant_api.rs` and `tests/plant_c_program.rs` test it from Rust and from C.
#![no_std]

pub mod mass;
pub mod plant;
