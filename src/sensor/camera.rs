//! The pinhole camera model and `camera.json`.

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// Pinhole intrinsics K in pixels, OpenCV convention: pixel (u, v) has its
/// centre at integer coordinates, u to the right, v down.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: u32,
    pub height: u32,
}

impl Intrinsics {
    /// The intrinsics a MuJoCo 2.2 camera implies: square pixels with
    /// fy = (H/2) / tan(fovy/2) and the principal point at the image centre.
    pub fn from_fovy(fovy_degrees: f64, width: u32, height: u32) -> Intrinsics {
        let f = (height as f64 / 2.0) / (fovy_degrees.to_radians() / 2.0).tan();
        Intrinsics {
            fx: f,
            fy: f,
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
            width,
            height,
        }
    }

    /// Pixel coordinates of a camera-frame point; None behind the camera.
    pub fn project(&self, point_cam: &Point3<f64>) -> Option<(f64, f64)> {
        (point_cam.z > 0.0).then(|| {
            (
                self.fx * point_cam.x / point_cam.z + self.cx,
                self.fy * point_cam.y / point_cam.z + self.cy,
            )
        })
    }

    /// The pixel of a camera-frame point in front of the camera (z > 0; not checked).
    pub fn pixel(&self, p: &nalgebra::Vector3<f64>) -> [f64; 2] {
        [self.fx * p.x / p.z + self.cx, self.fy * p.y / p.z + self.cy]
    }

    /// The camera-frame point at pixel (u, v) with depth z (m).
    pub fn back_project(&self, u: f64, v: f64, z: f64) -> Point3<f64> {
        Point3::new((u - self.cx) * z / self.fx, (v - self.cy) * z / self.fy, z)
    }

    /// Unit ray through pixel (u, v).
    pub fn ray(&self, u: f64, v: f64) -> Vector3<f64> {
        self.back_project(u, v, 1.0).coords.normalize()
    }
}

/// A named depth camera's image size and focal length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraPreset {
    pub name: &'static str,
    pub width: u32,
    pub height: u32,
    /// fx = fy (px): MuJoCo 2.2 cameras have square pixels.
    pub focal: f64,
}

/// The cameras the suites can name.
pub const CAMERA_PRESETS: [CameraPreset; 2] = [
    CameraPreset {
        name: "kinect_v1",
        width: 640,
        height: 480,
        focal: 525.0,
    },
    CameraPreset {
        name: "realsense_d435",
        width: 640,
        height: 480,
        focal: 615.0,
    },
];

impl CameraPreset {
    pub fn by_name(name: &str) -> Option<CameraPreset> {
        CAMERA_PRESETS.iter().copied().find(|p| p.name == name)
    }

    /// The vertical field of view MuJoCo needs for this focal length (deg).
    pub fn fovy_deg(&self) -> f64 {
        2.0 * (self.height as f64 / 2.0 / self.focal).atan().to_degrees()
    }

    pub fn intrinsics(&self) -> Intrinsics {
        Intrinsics::from_fovy(self.fovy_deg(), self.width, self.height)
    }
}

/// `camera.json` as written next to a frame (README, 'Rendering a model').
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraFile {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
    pub width: u32,
    pub height: u32,
    /// Metres per unit of `depth.png` (0.001: millimetres).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub depth_scale: Option<f64>,
    /// Camera pose in the world, 4x4 row-major, OpenCV camera axes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub world_from_camera: Option<[[f64; 4]; 4]>,
    /// The plane the objects stand on, when known (a calibrated table):
    /// (nx, ny, nz, d) of n . p + d = 0 in the camera frame (m). The
    /// detector then takes it as the support instead of finding one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub support_plane: Option<[f64; 4]>,
}

impl From<&CameraFile> for Intrinsics {
    fn from(c: &CameraFile) -> Intrinsics {
        Intrinsics {
            fx: c.fx,
            fy: c.fy,
            cx: c.cx,
            cy: c.cy,
            width: c.width,
            height: c.height,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_round_trip_their_focal_length() {
        for p in CAMERA_PRESETS {
            assert!((p.intrinsics().fx - p.focal).abs() < 1e-9, "{}", p.name);
        }
        assert!(CameraPreset::by_name("kinect_v2").is_none());
    }

    #[test]
    fn project_inverts_back_project() {
        let k = Intrinsics::from_fovy(45.0, 640, 480);
        assert!((k.fy - 240.0 / (22.5f64).to_radians().tan()).abs() < 1e-9);
        let p = k.back_project(100.0, 400.0, 0.8);
        let (u, v) = k.project(&p).unwrap();
        assert!((u - 100.0).abs() < 1e-9 && (v - 400.0).abs() < 1e-9);
        assert!(k.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
    }
}
