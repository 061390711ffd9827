//! Sensors: the camera model, `Frame`s and their files.

pub mod camera;
pub mod frame;

pub use camera::{CameraFile, Intrinsics};
pub use frame::Frame;
