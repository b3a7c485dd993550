//! Hard-disk-drive VCM servo with LuGre pivot friction, its robust adaptive RBFNN controller and
//! a PID baseline, exported as FMI 2.0 co-simulation FMUs.
//!
//! The physics and control modules (`plant`, `integrator`, `rbf`, `adaptive`, `pid`,
//! `reference`, `closed_loop`) are plain Rust and know nothing of FMI.

pub mod adaptive;
pub mod closed_loop;
mod exponential;
pub mod integrator;
pub mod params;
pub mod pid;
pub mod plant;
pub mod rbf;
pub mod reference;
pub mod trig;

pub mod fmi;
pub mod fmi3;
pub mod models;
