//! Sensors: the camera model, `Frame`s, and their files (read and written).

pub mod camera;
pub mod canvas;
pub mod frame;
pub mod noise;
pub mod pcd;
pub mod read;

pub use camera::{CameraFile, Intrinsics};
pub use frame::Frame;
