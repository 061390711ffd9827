//! edgegrasp: a simulation-in-the-loop evaluation harness for the edge-based
//! grasp-handle detector of Kundu & Kumar, on MuJoCo 2.2.
//!
//! Dependencies point one way: `sim -> sensor -> geometry`. `unsafe` code lives
//! only in [`sim::mujoco`].

#![deny(unsafe_code)]

pub mod commands;
pub mod detector;
pub mod error;
pub mod eval;
pub mod files;
pub mod geometry;
pub mod gripper;
pub mod scene;
pub mod sensor;
pub mod sim;

pub use error::{Error, Result};
