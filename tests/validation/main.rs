//! Physics validation of plugflow, in release mode. One module per physical check; each test states the
//! quantity, its reference (formula, paper or peer code), the tolerance and why that tolerance.
//!
//! New checks go in a new module here, named after the physics.

mod channel;
mod suspension;
mod temperature_and_pressure;
mod viscosity;
