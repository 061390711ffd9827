//! Simulation: MuJoCo physics and rendering, and rapier3d as a second
//! engine for the grasp trial (`rapier`). `mujoco` is the binding layer
//! (the only `unsafe` in edgegrasp); this module turns its renders into `Frame`s.

#[allow(unsafe_code)]
pub mod mujoco;
pub mod rapier;
pub mod trial;

use crate::error::{Error, Result};
use crate::sensor::{Frame, Intrinsics, frame};
use mujoco::{Data, ObjectKind, RenderOptions, Renderer};
use std::path::{Path, PathBuf};

/// What a simulated camera sees: the sensor frame and, as ground truth, the
/// body id under each pixel (0 = world).
#[derive(Clone, Debug, PartialEq)]
pub struct CameraView {
    pub frame: Frame,
    pub segmentation: Vec<u32>,
}

/// Renders the named model camera into a `Frame` with its intrinsics and pose.
pub fn render_camera(
    renderer: &mut Renderer<'_>,
    data: &mut Data<'_>,
    camera: &str,
    options: &RenderOptions,
) -> Result<CameraView> {
    let model = data.model();
    let Some(id) = model.id(ObjectKind::Camera, camera) else {
        let names: Vec<String> = (0..model.ncam())
            .filter_map(|i| model.name(ObjectKind::Camera, i))
            .collect();
        return Err(Error::Usage(format!(
            "no camera named '{camera}' (the model has: {})",
            names.join(", ")
        )));
    };
    let fovy = model.camera_fovy(id);
    if !(fovy > 0.0 && fovy < 180.0) {
        return Err(Error::Usage(format!(
            "camera '{camera}': fovy must be within (0, 180) degrees, got {fovy}"
        )));
    }
    let images = renderer.render(data, id, options)?;
    let intrinsics = Intrinsics::from_fovy(fovy, images.width, images.height);
    let world_from_camera =
        crate::geometry::world_from_camera_opencv(data.camera_pos(id), data.camera_rot(id));
    Ok(CameraView {
        frame: Frame {
            color: images.rgb,
            depth: images.depth,
            intrinsics,
            world_from_camera: Some(world_from_camera),
            support_plane: None,
        },
        segmentation: images.segmentation,
    })
}

/// Writes a view as `color.png`, `depth.png`, `camera.json` and (when
/// rendered) `segmentation.png` (uint16 body id) into `dir`.
pub fn write_camera_view(dir: &Path, view: &CameraView) -> Result<Vec<PathBuf>> {
    let (w, h) = (view.frame.width(), view.frame.height());
    let mut extra = Vec::new();
    if !view.segmentation.is_empty() {
        let ids: Vec<u16> = view
            .segmentation
            .iter()
            .map(|&b| b.min(u16::MAX as u32) as u16)
            .collect();
        extra.push(("segmentation.png", frame::encode_u16_png(&ids, w, h)?));
    }
    frame::write_frame(dir, &view.frame, extra)
}
