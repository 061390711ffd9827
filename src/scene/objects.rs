//! The object library: analogues of the paper's ten test objects at real
//! sizes and masses, and random primitives like the "blocks" of public
//! clutter benchmarks. One definition per object gives both its MJCF geoms
//! and its exact parry shape, so labels use the geometry the physics uses.

use crate::geometry::collision::{Compound, Primitive};
use nalgebra::{Isometry3, Vector3};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The table's colour: objects in it show no colour edge at their border.
pub const TABLE_RGBA: [f64; 4] = [0.62, 0.52, 0.40, 1.0];

/// One primitive of an object, in the object's frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Part {
    pub shape: Primitive,
    pub pos: [f64; 3],
    /// Orientation (w, x, y, z).
    pub quat: [f64; 4],
    pub rgba: [f64; 4],
}

/// An object: its parts, mass and the orientations it rests in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectDef {
    pub name: String,
    pub parts: Vec<Part>,
    /// Total mass (kg), spread over the parts by volume.
    pub mass: f64,
    /// Sliding friction coefficient.
    pub friction: f64,
    /// Stable resting orientations on a table (w, x, y, z), the first the most common.
    pub rest_poses: Vec<[f64; 4]>,
}

const IDENTITY: [f64; 4] = [1.0, 0.0, 0.0, 0.0];
/// 90 degrees about x: a z-axis cylinder lies along y; a box stands on its side.
const ABOUT_X: [f64; 4] = [
    std::f64::consts::FRAC_1_SQRT_2,
    std::f64::consts::FRAC_1_SQRT_2,
    0.0,
    0.0,
];
/// 90 degrees about y.
const ABOUT_Y: [f64; 4] = [
    std::f64::consts::FRAC_1_SQRT_2,
    0.0,
    std::f64::consts::FRAC_1_SQRT_2,
    0.0,
];

fn part(shape: Primitive, pos: [f64; 3], rgba: [f64; 4]) -> Part {
    Part {
        shape,
        pos,
        quat: IDENTITY,
        rgba,
    }
}

fn cuboid(hx: f64, hy: f64, hz: f64) -> Primitive {
    Primitive::Box { half: [hx, hy, hz] }
}

fn cylinder(radius: f64, half_height: f64) -> Primitive {
    Primitive::Cylinder {
        radius,
        half_height,
    }
}

/// The ten analogues of the paper's test objects.
pub fn paper_objects() -> Vec<ObjectDef> {
    let obj = |name: &str, parts: Vec<Part>, mass: f64, rest_poses: Vec<[f64; 4]>| ObjectDef {
        name: name.to_string(),
        parts,
        mass,
        friction: 0.8,
        rest_poses,
    };
    let white = [0.93, 0.93, 0.90, 1.0];
    let red = [0.80, 0.12, 0.10, 1.0];
    vec![
        // Striped along its length: colour edges inside every long face.
        obj(
            "toothpaste_box",
            vec![
                part(cuboid(0.095, 0.0075, 0.0175), [0.0, -0.015, 0.0], red),
                part(cuboid(0.095, 0.0075, 0.0175), [0.0, 0.0, 0.0], white),
                part(cuboid(0.095, 0.0075, 0.0175), [0.0, 0.015, 0.0], red),
            ],
            0.15,
            vec![IDENTITY, ABOUT_X],
        ),
        obj(
            "cup_with_handle",
            vec![
                part(
                    cylinder(0.04, 0.0475),
                    [0.0, 0.0, 0.0],
                    [0.20, 0.45, 0.75, 1.0],
                ),
                part(
                    cuboid(0.006, 0.008, 0.03),
                    [0.052, 0.0, 0.0],
                    [0.20, 0.45, 0.75, 1.0],
                ),
                part(
                    cuboid(0.008, 0.008, 0.005),
                    [0.044, 0.0, 0.025],
                    [0.20, 0.45, 0.75, 1.0],
                ),
                part(
                    cuboid(0.008, 0.008, 0.005),
                    [0.044, 0.0, -0.025],
                    [0.20, 0.45, 0.75, 1.0],
                ),
            ],
            0.30,
            vec![IDENTITY],
        ),
        // The table's own colour: only depth edges mark its border.
        obj(
            "soap_bar",
            vec![part(cuboid(0.045, 0.03, 0.015), [0.0; 3], TABLE_RGBA)],
            0.10,
            vec![IDENTITY, ABOUT_X],
        ),
        obj(
            "glue_bottle",
            vec![
                part(
                    cylinder(0.025, 0.05),
                    [0.0, 0.0, 0.0],
                    [0.95, 0.85, 0.20, 1.0],
                ),
                part(
                    cylinder(0.011, 0.012),
                    [0.0, 0.0, 0.062],
                    [0.90, 0.40, 0.10, 1.0],
                ),
            ],
            0.12,
            vec![IDENTITY, ABOUT_X],
        ),
        obj(
            "battery",
            vec![part(
                cylinder(0.013, 0.025),
                [0.0; 3],
                [0.15, 0.15, 0.15, 1.0],
            )],
            0.065,
            vec![ABOUT_X, IDENTITY],
        ),
        obj(
            "binder_clip",
            vec![
                part(
                    cuboid(0.016, 0.016, 0.009),
                    [0.0; 3],
                    [0.10, 0.10, 0.10, 1.0],
                ),
                part(
                    cuboid(0.016, 0.002, 0.012),
                    [0.0, 0.0, 0.02],
                    [0.75, 0.75, 0.78, 1.0],
                ),
            ],
            0.015,
            vec![IDENTITY],
        ),
        obj(
            "cleaning_brush",
            vec![
                part(
                    cuboid(0.075, 0.014, 0.01),
                    [-0.03, 0.0, 0.0],
                    [0.20, 0.60, 0.25, 1.0],
                ),
                part(
                    cuboid(0.03, 0.025, 0.015),
                    [0.075, 0.0, 0.005],
                    [0.85, 0.85, 0.80, 1.0],
                ),
            ],
            0.10,
            vec![IDENTITY],
        ),
        obj(
            "bottle_brush",
            vec![
                part(
                    cylinder(0.007, 0.09),
                    [0.0, 0.0, -0.04],
                    [0.70, 0.10, 0.60, 1.0],
                ),
                part(
                    cylinder(0.022, 0.04),
                    [0.0, 0.0, 0.09],
                    [0.95, 0.95, 0.95, 1.0],
                ),
            ],
            0.06,
            vec![ABOUT_Y],
        ),
        obj(
            "coffee_jar",
            vec![
                part(
                    cylinder(0.037, 0.055),
                    [0.0, 0.0, 0.0],
                    [0.45, 0.25, 0.12, 1.0],
                ),
                part(
                    cylinder(0.038, 0.01),
                    [0.0, 0.0, 0.065],
                    [0.85, 0.10, 0.10, 1.0],
                ),
            ],
            0.35,
            vec![IDENTITY],
        ),
        obj(
            "tissue_pack",
            vec![part(
                cuboid(0.0525, 0.0375, 0.0175),
                [0.0; 3],
                [0.95, 0.95, 1.0, 1.0],
            )],
            0.04,
            vec![IDENTITY, ABOUT_X],
        ),
    ]
}

/// The name of the random primitives in an object set.
pub const PRIMITIVES: &str = "primitives";

/// A random block: a box (edges 2-7 cm), cylinder (radius 1-3.5 cm, height
/// 3-12 cm) or capsule, density 500 kg/m^3, a random colour.
pub fn random_primitive(rng: &mut ChaCha8Rng, index: usize) -> ObjectDef {
    let mut u = |lo: f64, hi: f64| lo + (hi - lo) * super::uniform(rng);
    let kind = (u(0.0, 3.0) as usize).min(2);
    let rgba = [u(0.1, 0.95), u(0.1, 0.95), u(0.1, 0.95), 1.0];
    let (shape, rest) = match kind {
        0 => (
            cuboid(u(0.01, 0.035), u(0.01, 0.035), u(0.01, 0.035)),
            vec![IDENTITY, ABOUT_X, ABOUT_Y],
        ),
        1 => (
            cylinder(u(0.01, 0.035), u(0.015, 0.06)),
            vec![IDENTITY, ABOUT_X],
        ),
        _ => (
            Primitive::Capsule {
                radius: u(0.01, 0.03),
                half_height: u(0.01, 0.05),
            },
            vec![ABOUT_X],
        ),
    };
    let mass = (500.0 * shape.volume()).max(0.01);
    ObjectDef {
        name: format!("primitive_{index}"),
        parts: vec![part(shape, [0.0; 3], rgba)],
        mass,
        friction: 0.8,
        rest_poses: rest,
    }
}

impl ObjectDef {
    fn part_pose(p: &Part) -> Isometry3<f64> {
        crate::geometry::pose_wxyz(p.pos, p.quat)
    }

    /// The exact shape, for collision queries.
    pub fn shape(&self) -> Compound {
        Compound::new(
            &self
                .parts
                .iter()
                .map(|p| (Self::part_pose(p), p.shape))
                .collect::<Vec<_>>(),
        )
    }

    /// Axis-aligned bounds of the object in its own frame: (min, max) corners.
    pub fn bounds(&self) -> (Vector3<f64>, Vector3<f64>) {
        let mut lo = Vector3::repeat(f64::MAX);
        let mut hi = Vector3::repeat(f64::MIN);
        for p in &self.parts {
            let pose = Self::part_pose(p);
            let h = p.shape.half_extents();
            for corner in crate::geometry::box_corners(-h, h) {
                let c = pose * nalgebra::Point3::from(corner);
                lo = lo.inf(&c.coords);
                hi = hi.sup(&c.coords);
            }
        }
        (lo, hi)
    }

    /// The MJCF geoms of the object (inside its body), masses by volume.
    pub fn mjcf_geoms(&self, body: &str) -> String {
        let total: f64 = self.parts.iter().map(|p| p.shape.volume()).sum();
        let mut out = String::new();
        for (k, p) in self.parts.iter().enumerate() {
            let size = match p.shape {
                Primitive::Box { half } => format!("{} {} {}", half[0], half[1], half[2]),
                Primitive::Cylinder {
                    radius,
                    half_height,
                }
                | Primitive::Capsule {
                    radius,
                    half_height,
                } => {
                    format!("{radius} {half_height}")
                }
                Primitive::Sphere { radius } => format!("{radius}"),
            };
            let kind = match p.shape {
                Primitive::Box { .. } => "box",
                Primitive::Cylinder { .. } => "cylinder",
                Primitive::Capsule { .. } => "capsule",
                Primitive::Sphere { .. } => "sphere",
            };
            let mass = self.mass * p.shape.volume() / total;
            let [r, g, b, a] = p.rgba;
            let ([x, y, z], [qw, qx, qy, qz]) = (p.pos, p.quat);
            out.push_str(&format!(
                r#"<geom name="{body}_{k}" type="{kind}" size="{size}" pos="{x} {y} {z}" quat="{qw} {qx} {qy} {qz}" rgba="{r} {g} {b} {a}" mass="{mass}" friction="{} 0.01 0.0002" condim="6"/>"#,
                self.friction
            ));
        }
        out
    }
}

/// Looks an object up by name among the paper's ten.
pub fn by_name(name: &str) -> Option<ObjectDef> {
    paper_objects().into_iter().find(|o| o.name == name)
}
