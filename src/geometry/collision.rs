//! The one boundary between nalgebra (edgegrasp's maths) and parry's glam
//! types (converted by nalgebra's `convert-glam033`): exact collision queries
//! on the true shapes.

use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use parry3d_f64::math::{Pose, Rotation, Vector};
use parry3d_f64::shape::{Ball, Capsule, Cuboid, Cylinder, SharedShape};

/// A primitive in MuJoCo's conventions: cylinders and capsules along local z.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Primitive {
    /// Half extents (m).
    Box {
        half: [f64; 3],
    },
    /// Radius and half height along z (m).
    Cylinder {
        radius: f64,
        half_height: f64,
    },
    /// Radius and half length of the segment along z (m).
    Capsule {
        radius: f64,
        half_height: f64,
    },
    Sphere {
        radius: f64,
    },
}

impl Primitive {
    /// Half extents of the primitive's own bounding box (m).
    pub fn half_extents(&self) -> Vector3<f64> {
        match *self {
            Primitive::Box { half } => Vector3::from(half),
            Primitive::Cylinder {
                radius,
                half_height,
            } => Vector3::new(radius, radius, half_height),
            Primitive::Capsule {
                radius,
                half_height,
            } => Vector3::new(radius, radius, half_height + radius),
            Primitive::Sphere { radius } => Vector3::repeat(radius),
        }
    }

    pub fn volume(&self) -> f64 {
        use std::f64::consts::PI;
        match *self {
            Primitive::Box { half } => 8.0 * half[0] * half[1] * half[2],
            Primitive::Cylinder {
                radius,
                half_height,
            } => PI * radius * radius * 2.0 * half_height,
            Primitive::Capsule {
                radius,
                half_height,
            } => PI * radius * radius * 2.0 * half_height + 4.0 / 3.0 * PI * radius.powi(3),
            Primitive::Sphere { radius } => 4.0 / 3.0 * PI * radius.powi(3),
        }
    }

    /// parry's shape, and the local rotation that maps parry's y-axis
    /// cylinders onto MuJoCo's z-axis ones.
    pub(crate) fn parry(&self) -> (SharedShape, UnitQuaternion<f64>) {
        let y_to_z =
            UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
        match *self {
            Primitive::Box { half } => (
                SharedShape::new(Cuboid::new(Vector::new(half[0], half[1], half[2]))),
                UnitQuaternion::identity(),
            ),
            Primitive::Cylinder {
                radius,
                half_height,
            } => (SharedShape::new(Cylinder::new(half_height, radius)), y_to_z),
            Primitive::Capsule {
                radius,
                half_height,
            } => (
                SharedShape::new(Capsule::new_z(half_height, radius)),
                UnitQuaternion::identity(),
            ),
            Primitive::Sphere { radius } => (
                SharedShape::new(Ball::new(radius)),
                UnitQuaternion::identity(),
            ),
        }
    }
}

/// parry's (glam) pose of a nalgebra isometry.
pub(crate) fn to_pose(p: &Isometry3<f64>) -> Pose {
    Pose::from_parts(
        Vector::from(p.translation.vector),
        Rotation::from(p.rotation),
    )
}

/// A rigid shape made of primitives at poses in its own frame.
#[derive(Clone)]
pub struct Compound {
    shape: SharedShape,
}

impl Compound {
    pub fn new(parts: &[(Isometry3<f64>, Primitive)]) -> Compound {
        let shapes = parts
            .iter()
            .map(|(pose, prim)| {
                let (shape, fix) = prim.parry();
                (
                    to_pose(&Isometry3::from_parts(
                        pose.translation,
                        pose.rotation * fix,
                    )),
                    shape,
                )
            })
            .collect();
        Compound {
            shape: SharedShape::compound(shapes),
        }
    }

    /// Whether two shapes at world poses overlap or come closer than `margin` (m).
    pub fn near(
        &self,
        pose: &Isometry3<f64>,
        other: &Compound,
        other_pose: &Isometry3<f64>,
        margin: f64,
    ) -> bool {
        parry3d_f64::query::distance(
            &to_pose(pose),
            &*self.shape,
            &to_pose(other_pose),
            &*other.shape,
        )
        .map_or(true, |d| d.distance <= margin)
    }
}

/// Something a moving box can hit: a compound at a pose, or the table's half-space z <= 0.
pub enum Obstacle<'a> {
    Shape(&'a Compound, Isometry3<f64>),
    Table,
}

impl Obstacle<'_> {
    fn parts(&self) -> (Pose, SharedShape) {
        match self {
            Obstacle::Shape(c, pose) => (to_pose(pose), c.shape.clone()),
            Obstacle::Table => (
                Pose::IDENTITY,
                SharedShape::new(parry3d_f64::shape::HalfSpace::new(Vector::Z)),
            ),
        }
    }

    /// Whether a box (half extents, pose) overlaps this obstacle.
    pub fn overlaps_box(&self, half: Vector3<f64>, pose: &Isometry3<f64>) -> bool {
        let (p, shape) = self.parts();
        let cuboid = Cuboid::new(Vector::from(half));
        parry3d_f64::query::intersection_test(&to_pose(pose), &cuboid, &p, &*shape)
            .map_or(true, |i| i.intersecting)
    }

    /// A box moving from `pose` by `travel` (m, world): the fraction of the
    /// travel at first contact, the contact point on the obstacle and its
    /// outward normal there (world). None when it never touches.
    pub fn cast_box(
        &self,
        half: Vector3<f64>,
        pose: &Isometry3<f64>,
        travel: Vector3<f64>,
    ) -> Option<(f64, Vector3<f64>, Vector3<f64>)> {
        let (p, shape) = self.parts();
        let cuboid = Cuboid::new(Vector::from(half));
        let options = parry3d_f64::query::ShapeCastOptions::with_max_time_of_impact(1.0);
        let hit = parry3d_f64::query::cast_shapes(
            &to_pose(pose),
            Vector::from(travel),
            &cuboid,
            &p,
            Vector::ZERO,
            &*shape,
            options,
        )
        .ok()
        .flatten()?;
        let point = p.transform_point(hit.witness2);
        let normal = p.rotation * hit.normal2;
        Some((
            hit.time_of_impact,
            Vector3::from(point),
            Vector3::from(normal),
        ))
    }
}
