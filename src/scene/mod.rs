//! Scenes: the object library, scene suites, seeded clutter generation with
//! MuJoCo settling, and the MJCF of a settled scene.

pub mod objects;
pub mod suite;

pub(crate) use crate::geometry::uniform;

pub mod generate;
pub mod mjcf;
pub mod preview;

use crate::error::{Error, Result};
use crate::gripper::GripperModel;
use crate::sensor::noise::NoiseModel;
use objects::ObjectDef;
use serde::{Deserialize, Serialize};
use std::path::Path;
pub use suite::{Mode, Suite, Support};

/// One object of a scene and where it settled.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneObject {
    /// The MJCF body name, `obj_<k>`.
    pub body: String,
    pub def: ObjectDef,
    /// World position (m) and orientation (w, x, y, z) of the body frame.
    pub pos: [f64; 3],
    pub quat: [f64; 4],
}

/// The scene's camera: a preset at a pose on the spherical cap.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SceneCamera {
    pub preset: String,
    pub pos: [f64; 3],
    /// MuJoCo's camera x (right) and y (up) axes in the world.
    pub xyaxes: [f64; 6],
    pub fovy_deg: f64,
    pub width: u32,
    pub height: u32,
}

impl SceneCamera {
    fn validate(&self) -> Result<(), String> {
        if !(self.fovy_deg > 0.0 && self.fovy_deg < 180.0) {
            return Err(format!(
                "camera.fovy_deg: must be within (0, 180) degrees, got {}",
                self.fovy_deg
            ));
        }
        let pixels = self.width as u64 * self.height as u64;
        if pixels == 0 || pixels > crate::sensor::read::MAX_PIXELS {
            return Err(format!(
                "camera.width, camera.height: {}x{} is empty or above the {}-pixel limit",
                self.width,
                self.height,
                crate::sensor::read::MAX_PIXELS
            ));
        }
        if !self.pos.iter().chain(&self.xyaxes).all(|v| v.is_finite()) {
            return Err("camera.pos, camera.xyaxes: must be finite".into());
        }
        Ok(())
    }
}

/// How settling went.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SettleReport {
    /// Simulated seconds spent settling, all phases together.
    pub simulated_s: f64,
    /// Fastest object at the end (m/s).
    pub max_speed: f64,
    /// Whether every object came to rest within the time bound.
    pub at_rest: bool,
}

/// A generated scene: its spec and the settled poses. `scene.json` stores it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    pub suite: String,
    pub index: usize,
    pub seed: u64,
    pub mode: Mode,
    pub support: Support,
    pub objects: Vec<SceneObject>,
    /// Objects that left the support (or could not be placed), by name.
    pub removed: Vec<String>,
    pub camera: SceneCamera,
    pub noise: NoiseModel,
    pub gripper: GripperModel,
    pub settle: SettleReport,
}

impl Scene {
    pub fn to_json(&self) -> Vec<u8> {
        serde_json::to_vec_pretty(self).expect("scenes serialise")
    }

    pub fn from_file(path: &Path) -> Result<Scene> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::input(path, format!("cannot read: {e}")))?;
        Self::from_json(&text).map_err(|m| Error::input(path, m))
    }

    /// A scene from the text of a `scene.json`, checked as [`Scene::from_file`] does.
    pub fn from_json(text: &str) -> Result<Scene, String> {
        let scene: Scene =
            crate::files::from_json(text).map_err(|e| format!("not a scene file: {e}"))?;
        scene.noise.validate("noise")?;
        scene.camera.validate()?;
        for (k, o) in scene.objects.iter().enumerate() {
            let q = o.quat.iter().map(|v| v * v).sum::<f64>();
            if !o.pos.iter().chain(&o.quat).all(|v| v.is_finite()) || q < 1e-12 {
                return Err(format!(
                    "objects[{k}].pos, objects[{k}].quat: must be finite (and the quaternion non-zero)"
                ));
            }
        }
        if scene.objects.len() > suite::MAX_OBJECTS {
            return Err(format!(
                "objects: {} objects, at most {} are supported",
                scene.objects.len(),
                suite::MAX_OBJECTS
            ));
        }
        Ok(scene)
    }

    /// The MJCF of the settled scene.
    pub fn mjcf(&self) -> String {
        mjcf::scene_mjcf(
            &self.support,
            &self.objects,
            None,
            &self.camera,
            &self.gripper,
        )
    }
}

impl Scene {
    /// The settled scene as rapier simulates it: the table top (the plane
    /// z = 0, as MuJoCo's table plane collides), the bin's walls where there
    /// is one, and every object at its pose with its parts, mass and friction.
    pub fn rapier_world(&self) -> crate::sim::rapier::WorldSpec {
        use crate::geometry::collision::Primitive;
        use nalgebra::Isometry3;
        let mut fixed = Vec::new();
        if self.support == Support::Bin {
            for (centre, half) in
                mjcf::wall_boxes((mjcf::BIN_INNER[0], mjcf::BIN_INNER[1], mjcf::BIN_HEIGHT))
            {
                fixed.push((
                    Isometry3::translation(centre[0], centre[1], centre[2]),
                    Primitive::Box { half },
                    mjcf::WALL_FRICTION,
                ));
            }
        }
        let bodies = self
            .objects
            .iter()
            .map(|o| crate::sim::rapier::BodySpec {
                name: o.body.clone(),
                parts: o
                    .def
                    .parts
                    .iter()
                    .map(|p| (crate::geometry::pose_wxyz(p.pos, p.quat), p.shape))
                    .collect(),
                mass: o.def.mass,
                friction: o.def.friction,
                pose: crate::geometry::pose_wxyz(o.pos, o.quat),
            })
            .collect();
        crate::sim::rapier::WorldSpec {
            table_friction: mjcf::TABLE_FRICTION,
            fixed,
            bodies,
        }
    }
}

/// A scene as its camera sees it.
pub struct SceneView {
    /// The perfect render and its segmentation (body ids).
    pub clean: crate::sim::CameraView,
    /// What the sensor returns: the render with the scene's noise.
    pub noisy: crate::sensor::Frame,
}

/// Mixed into the scene seed for the sensor noise, so that noise draws never
/// repeat the draws that built the scene.
const NOISE_STREAM: u64 = 0x6E6F_6973_6531;

impl Scene {
    /// Renders the scene's camera (gripper hidden) and applies its noise.
    pub fn render(&self) -> Result<SceneView> {
        self.render_frame(0)
    }

    /// The `frame`-th look of the camera at this scene: the same render,
    /// the noise drawn afresh for each frame (frame 0 is [`Scene::render`]'s).
    pub fn render_frame(&self, frame: u64) -> Result<SceneView> {
        let model = crate::sim::mujoco::Model::from_xml_str(&self.mjcf())?;
        self.render_with(&model, frame)
    }

    /// [`Scene::render_frame`] with the scene's model already compiled
    /// (from [`Scene::mjcf`]), so a caller that simulates it too compiles it once.
    pub fn render_with(&self, model: &crate::sim::mujoco::Model, frame: u64) -> Result<SceneView> {
        self.render_in(model, frame, &mut None)
    }

    /// [`Scene::render_with`] in the GL context `gl` holds (made when it
    /// holds none), handed back into it for the next scene on this thread.
    pub fn render_in(
        &self,
        model: &crate::sim::mujoco::Model,
        frame: u64,
        gl: &mut Option<crate::sim::mujoco::OffscreenContext>,
    ) -> Result<SceneView> {
        let mut data = crate::sim::mujoco::Data::new(model)?;
        let clean = self.render_clean_in(&mut data, gl)?;
        Ok(self.sensed(clean, frame))
    }

    /// The perfect render of the scene's camera (gripper hidden), in the GL
    /// context `gl` holds, as [`Scene::render_in`] makes it, of `data`: the
    /// scene's state at its model's reference configuration (a fresh or
    /// reset [`Data`](crate::sim::mujoco::Data); a caller that simulates the
    /// scene afterwards resets the same one instead of making another).
    pub fn render_clean_in(
        &self,
        data: &mut crate::sim::mujoco::Data<'_>,
        gl: &mut Option<crate::sim::mujoco::OffscreenContext>,
    ) -> Result<crate::sim::CameraView> {
        use crate::sim::mujoco::{OffscreenContext, RenderOptions, Renderer};
        let model = data.model();
        let context = match gl.take() {
            Some(c) => c,
            None => OffscreenContext::new()?,
        };
        let mut renderer = Renderer::in_context(model, context)?;
        let options = RenderOptions {
            hidden_groups: vec![crate::gripper::GRIPPER_GEOM_GROUP],
            ..Default::default()
        };
        let clean = crate::sim::render_camera(&mut renderer, data, "camera", &options)?;
        *gl = renderer.into_context();
        Ok(clean)
    }

    /// The `frame`-th noisy reading of a clean render: the scene's sensor
    /// noise, drawn from the scene's seed and the frame number.
    pub fn sensed(&self, clean: crate::sim::CameraView, frame: u64) -> SceneView {
        let noise_seed =
            (self.seed ^ NOISE_STREAM).wrapping_add(frame.wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let noisy = crate::sensor::noise::apply(&clean.frame, &self.noise, noise_seed);
        SceneView { clean, noisy }
    }

    /// Writes `scene.json` and `scene.xml` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<Vec<std::path::PathBuf>> {
        crate::files::write_files_atomically(
            dir,
            &[
                ("scene.json", self.to_json()),
                ("scene.xml", self.mjcf().into_bytes()),
            ],
        )
    }
}

impl SceneView {
    /// Writes the noisy frame (`color.png`, `depth.png`, `camera.json`; and
    /// `depth.npy`, unrounded: `detect` on it sees what `eval` saw), the clean
    /// depth (`depth_clean.png`) and `segmentation.png` into `dir`.
    pub fn write(&self, dir: &Path) -> Result<Vec<std::path::PathBuf>> {
        use crate::sensor::frame::{depth_to_mm, encode_u16_png, frame_files};
        let (w, h) = (self.noisy.width(), self.noisy.height());
        let ids: Vec<u16> = self
            .clean
            .segmentation
            .iter()
            .map(|&b| b.min(u16::MAX as u32) as u16)
            .collect();
        let mut files = frame_files(&self.noisy)?;
        files.extend([
            (
                "depth_clean.png",
                encode_u16_png(&depth_to_mm(&self.clean.frame.depth), w, h)?,
            ),
            ("segmentation.png", encode_u16_png(&ids, w, h)?),
        ]);
        crate::files::write_files_atomically(dir, &files)
    }
}
