//! edgegrasp: a simulation-in-the-loop evaluation harness for the edge-based
//! grasp-handle detector of Kundu & Kumar, on MuJoCo 2.2.
//!
//! Dependencies point one way: `sim -> sensor -> geometry`. `unsafe` code lives
//! only in [`sim::mujoco`].

#![deny(unsafe_code)]

/// Prints a report line to stdout; a closed pipe (`edgegrasp ... | head`)
/// ends the report, not the program with a panic.
#[macro_export]
macro_rules! outln {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

/// [`outln!`] without the newline.
#[macro_export]
macro_rules! out {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = write!(std::io::stdout(), $($t)*);
    }};
}

pub mod baselines;
pub mod commands;
pub mod detector;
pub mod error;
pub mod eval;
pub mod external;
pub mod files;
pub mod geometry;
pub mod gripper;
pub mod scene;
pub mod sensor;
pub mod sim;

pub use error::{Error, Result};
