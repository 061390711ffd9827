//! Shared helpers for the integration tests: inline MJCF and image readers.
#![allow(dead_code)]

use edgegrasp::sim::mujoco::{Data, Model, RenderOptions, Renderer};
use edgegrasp::sim::{CameraView, render_camera};
use nalgebra::{Matrix3, Vector3};

/// Runs the `edgegrasp` binary in `cwd`: (exit code, stdout, stderr).
pub fn edgegrasp_in(args: &[&str], cwd: &std::path::Path) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_edgegrasp"))
        .args(args)
        .current_dir(cwd)
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into(),
        String::from_utf8_lossy(&out.stderr).into(),
    )
}

/// Runs the `edgegrasp` binary in the repository root: (exit code, stdout, stderr).
pub fn edgegrasp(args: &[&str]) -> (i32, String, String) {
    edgegrasp_in(args, std::path::Path::new(env!("CARGO_MANIFEST_DIR")))
}

/// A world with a large grey ground plane at z = 0, explicit clip planes and
/// a purely ambient white headlight, so that every surface renders in exactly
/// the colour it was given.
pub fn world(width: u32, height: u32, bodies: &str, cameras: &str) -> String {
    format!(
        r#"<mujoco>
  <statistic extent="1" center="0 0 0"/>
  <visual>
    <global offwidth="{width}" offheight="{height}"/>
    <map znear="0.01" zfar="50"/>
    <headlight ambient="1 1 1" diffuse="0 0 0" specular="0 0 0"/>
  </visual>
  <asset>
    <material name="flat" emission="0" specular="0" shininess="0" reflectance="0"/>
  </asset>
  <worldbody>
    <geom name="ground" type="plane" size="20 20 .1" rgba=".5 .5 .5 1"/>
    {bodies}
    {cameras}
  </worldbody>
</mujoco>"#
    )
}

/// Renders `camera` of an MJCF string once, in its reference configuration.
pub fn render_xml(xml: &str, camera: &str) -> CameraView {
    let model = Model::from_xml_str(xml).expect("model compiles");
    let mut data = Data::new(&model).expect("data");
    let mut renderer = Renderer::new(&model).expect("renderer");
    render_camera(&mut renderer, &mut data, camera, &RenderOptions::default()).expect("render")
}

/// Reads a 16-bit grey PNG.
pub fn read_u16_png(path: &std::path::Path) -> (u32, u32, Vec<u16>) {
    let img = image::open(path).expect("png").into_luma16();
    (img.width(), img.height(), img.into_raw())
}

/// A pinhole camera defined here from first principles (MuJoCo's `xyaxes`
/// and `fovy`), to check the renderer's images against independent maths.
pub struct TestCamera {
    pub pos: Vector3<f64>,
    /// Columns: OpenCV camera axes (x right, y down, z forward) in the world.
    pub world_from_cv: Matrix3<f64>,
    pub f: f64,
    pub cx: f64,
    pub cy: f64,
    pub fovy_deg: f64,
    x: Vector3<f64>,
    y: Vector3<f64>,
}

impl TestCamera {
    pub fn new(
        pos: [f64; 3],
        x: [f64; 3],
        y: [f64; 3],
        fovy_deg: f64,
        width: u32,
        height: u32,
    ) -> TestCamera {
        let (x, y) = (Vector3::from(x).normalize(), Vector3::from(y).normalize());
        let z = x.cross(&y);
        TestCamera {
            pos: Vector3::from(pos),
            world_from_cv: Matrix3::from_columns(&[x, -y, -z]),
            f: (height as f64 / 2.0) / (fovy_deg.to_radians() / 2.0).tan(),
            cx: (width as f64 - 1.0) / 2.0,
            cy: (height as f64 - 1.0) / 2.0,
            fovy_deg,
            x,
            y,
        }
    }

    /// The MJCF element for this camera.
    pub fn xml(&self, name: &str) -> String {
        let (p, x, y) = (self.pos, self.x, self.y);
        format!(
            r#"<camera name="{name}" pos="{} {} {}" xyaxes="{} {} {} {} {} {}" fovy="{}"/>"#,
            p.x, p.y, p.z, x.x, x.y, x.z, y.x, y.y, y.z, self.fovy_deg
        )
    }

    /// World direction of the ray through pixel (u, v), scaled to unit camera depth.
    pub fn ray(&self, u: f64, v: f64) -> Vector3<f64> {
        self.world_from_cv * Vector3::new((u - self.cx) / self.f, (v - self.cy) / self.f, 1.0)
    }

    /// Pixel coordinates of a world point.
    pub fn project(&self, world: Vector3<f64>) -> (f64, f64) {
        let p = self.world_from_cv.transpose() * (world - self.pos);
        (self.f * p.x / p.z + self.cx, self.f * p.y / p.z + self.cy)
    }
}

/// Kinect-like intrinsics at 640x480: fovy giving fx = fy = 525 px.
pub const KINECT_FOVY_DEG: f64 = 49.134_343;

/// A 640x480 camera `distance` from `target`, tilted `tilt_deg` from vertical
/// towards -y, looking at the target.
pub fn camera_looking_down(target: [f64; 3], distance: f64, tilt_deg: f64) -> TestCamera {
    let (s, c) = tilt_deg.to_radians().sin_cos();
    let pos = [
        target[0],
        target[1] - distance * s,
        target[2] + distance * c,
    ];
    TestCamera::new(pos, [1.0, 0.0, 0.0], [0.0, c, s], KINECT_FOVY_DEG, 640, 480)
}

/// Renders `bodies` on the ground plane with `cam` and runs the default detector.
pub fn detect_scene(
    bodies: &str,
    cam: &TestCamera,
) -> (
    CameraView,
    edgegrasp::detector::Detector,
    edgegrasp::detector::Detection,
) {
    let view = render_xml(&world(640, 480, bodies, &cam.xml("cam")), "cam");
    let detector = edgegrasp::detector::Detector::new(
        edgegrasp::detector::DetectorConfig::default(),
        edgegrasp::gripper::GripperModel::franka_hand(),
    );
    let detection = detector.detect(&view.frame);
    (view, detector, detection)
}

/// Distance of pixel `p` from the infinite image line through `a` and `b`.
pub fn distance_to_line(p: [f64; 2], a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    ((p[0] - a.0) * dy - (p[1] - a.1) * dx).abs() / dx.hypot(dy)
}

/// The detector's stages 0, 1 and 3a on a frame, for tests that build
/// hypotheses by hand.
pub struct Stages {
    pub config: edgegrasp::detector::DetectorConfig,
    pub hand: edgegrasp::gripper::GripperModel,
    pub cloud: edgegrasp::detector::cloud::Cloud,
    pub segmentation: edgegrasp::detector::segments::Segmentation,
    pub edges: edgegrasp::detector::edges::Edges,
    /// The table, as the detector finds it.
    pub support: Option<edgegrasp::detector::support::Support>,
}

/// `frame` as the suites' Kinect v1 sees it (depth noise, colour sigma 2), draw `seed`.
pub fn kinect_noise(frame: &edgegrasp::sensor::Frame, seed: u64) -> edgegrasp::sensor::Frame {
    use edgegrasp::sensor::noise::{DepthNoise, NoiseModel, apply};
    let model = NoiseModel {
        depth: DepthNoise::KinectV1,
        color_sigma: 2.0,
    };
    apply(frame, &model, seed)
}

pub fn stages(frame: &edgegrasp::sensor::Frame) -> Stages {
    use edgegrasp::detector::{cloud, edges, segments};
    let config = edgegrasp::detector::DetectorConfig::default();
    let cloud = cloud::build_cloud(frame, &config);
    let segmentation = segments::grow_segments(&cloud, &config);
    let edges = edges::detect_edges(frame, &cloud, &config);
    let support = edgegrasp::detector::support::find_support(&cloud, &config);
    Stages {
        support,
        config,
        hand: edgegrasp::gripper::GripperModel::franka_hand(),
        cloud,
        segmentation,
        edges,
    }
}

impl Stages {
    /// The stage-1 hypothesis on `seg` closing along `closing` at `offset`
    /// from its centroid (with the frame's support), and its boundary lines.
    pub fn hypothesis_and_lines(
        &self,
        seg: &edgegrasp::detector::segments::Segment,
        closing: Vector3<f64>,
        offset: Vector3<f64>,
    ) -> (
        edgegrasp::detector::gap::GapHypothesis,
        edgegrasp::detector::boundary::BoundaryLines,
    ) {
        use edgegrasp::detector::{boundary, gap};
        let support = self.support.as_ref();
        let h = gap::hypothesis_at(
            &self.cloud,
            seg,
            closing,
            offset,
            support,
            &self.hand,
            &self.config,
        )
        .expect("a hypothesis");
        let lines = boundary::boundary_lines(
            &self.cloud,
            &self.edges,
            &h,
            support,
            &self.hand,
            &self.config,
        );
        (h, lines)
    }

    /// The largest segment whose centroid lies within 1 cm of `point_cam`'s depth and 2 cm of it.
    pub fn segment_near(&self, point_cam: Vector3<f64>) -> &edgegrasp::detector::segments::Segment {
        self.segmentation
            .segments
            .iter()
            .filter(|s| (s.centroid - point_cam).norm() < 0.02)
            .max_by_key(|s| s.pixels.len())
            .expect("a segment at the point")
    }
}

/// A scene of one object resting at height `z` on the table, seen by `camera`,
/// with the Franka hand: for trial and label tests that need no generation.
pub fn single_object_scene(
    shape: edgegrasp::geometry::collision::Primitive,
    z: f64,
    mass: f64,
    camera: edgegrasp::scene::SceneCamera,
) -> edgegrasp::scene::Scene {
    use edgegrasp::scene::objects::{ObjectDef, Part};
    use edgegrasp::scene::{Mode, Scene, SceneObject, SettleReport, Support};
    let def = ObjectDef {
        name: "thing".into(),
        parts: vec![Part {
            shape,
            pos: [0.0; 3],
            quat: [1.0, 0.0, 0.0, 0.0],
            rgba: [0.8, 0.2, 0.1, 1.0],
        }],
        mass,
        friction: 0.8,
        rest_poses: vec![[1.0, 0.0, 0.0, 0.0]],
    };
    Scene {
        suite: "test".into(),
        index: 0,
        seed: 0,
        mode: Mode::Single,
        support: Support::Table,
        objects: vec![SceneObject {
            body: "obj_0".into(),
            def,
            pos: [0.0, 0.0, z],
            quat: [1.0, 0.0, 0.0, 0.0],
        }],
        removed: vec![],
        camera,
        noise: Default::default(),
        gripper: edgegrasp::gripper::GripperModel::franka_hand(),
        settle: SettleReport {
            simulated_s: 0.0,
            max_speed: 0.0,
            at_rest: true,
        },
    }
}

/// A `.npy` file (format 1.0) of raw little-endian `data`.
pub fn npy(dtype: &str, shape: &str, data: &[u8]) -> Vec<u8> {
    let mut header = format!("{{'descr': '{dtype}', 'fortran_order': False, 'shape': {shape}, }}");
    while (10 + header.len() + 1) % 64 != 0 {
        header.push(' ');
    }
    header.push('\n');
    let mut out = b"\x93NUMPY\x01\x00".to_vec();
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(data);
    out
}

/// CRC-32 (IEEE), for well-formed PNG chunks.
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// An object of one part, `mass` (kg), friction 0.8, resting on its base.
pub fn block(
    name: &str,
    shape: edgegrasp::geometry::collision::Primitive,
    mass: f64,
    rgba: [f64; 4],
) -> edgegrasp::scene::objects::ObjectDef {
    edgegrasp::scene::objects::ObjectDef {
        name: name.into(),
        parts: vec![edgegrasp::scene::objects::Part {
            shape,
            pos: [0.0; 3],
            quat: [1.0, 0.0, 0.0, 0.0],
            rgba,
        }],
        mass,
        friction: 0.8,
        rest_poses: vec![[1.0, 0.0, 0.0, 0.0]],
    }
}

pub fn cuboid(half: [f64; 3], mass: f64, rgba: [f64; 4]) -> edgegrasp::scene::objects::ObjectDef {
    block(
        "block",
        edgegrasp::geometry::collision::Primitive::Box { half },
        mass,
        rgba,
    )
}

/// The smoke suite's first scene (a camera 0.6 m away, 10 deg from
/// vertical, no noise) with these objects instead, at rest at (x, y).
pub fn scene_with(
    objects: Vec<(edgegrasp::scene::objects::ObjectDef, [f64; 2])>,
) -> edgegrasp::scene::Scene {
    let suite = edgegrasp::scene::Suite::from_file(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/smoke.toml"),
    )
    .unwrap();
    let mut scene = edgegrasp::scene::generate::generate(&suite, 0).unwrap();
    scene.objects = objects
        .into_iter()
        .enumerate()
        .map(|(k, (def, [x, y]))| {
            let z = -def.bounds().0.z;
            edgegrasp::scene::SceneObject {
                body: format!("obj_{k}"),
                def,
                pos: [x, y, z],
                quat: [1.0, 0.0, 0.0, 0.0],
            }
        })
        .collect();
    scene
}

pub const RED: [f64; 4] = [0.8, 0.2, 0.2, 1.0];
pub const BLUE: [f64; 4] = [0.2, 0.3, 0.8, 1.0];
