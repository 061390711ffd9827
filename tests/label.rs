//! The analytic label against geometry worked out by hand: a box gripped
//! across its 5 cm side is a true handle with a 5 cm contact width; the same
//! grasp 5 cm beyond the box meets nothing; a hand inside the table collides;
//! a cylinder gripped 2 cm off its axis has contact normals 53 degrees off the
//! closing line, outside the friction cone atan(0.5) = 26.6 degrees.

mod common;

use edgegrasp::eval::label::{LabelFailure, label};
use edgegrasp::geometry::collision::Primitive;
use edgegrasp::scene::SceneCamera;
use edgegrasp::sim::trial::Grasp;

fn scene_with(shape: Primitive, z: f64) -> edgegrasp::scene::Scene {
    let camera = SceneCamera {
        preset: "kinect_v1".into(),
        pos: [0.0, 0.0, 0.6],
        xyaxes: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        fovy_deg: 49.1,
        width: 64,
        height: 48,
    };
    common::single_object_scene(shape, z, 0.1, camera)
}

const DOWN: [f64; 3] = [0.0, 0.0, -1.0];

#[test]
fn box_across_its_short_side_is_a_true_handle() {
    let scene = scene_with(
        Primitive::Box {
            half: [0.06, 0.025, 0.02],
        },
        0.02,
    );
    let across = Grasp {
        tip: [0.0, 0.0, 0.015],
        approach: DOWN,
        closing: [0.0, 1.0, 0.0],
        opening: 0.08,
    };
    let l = label(&scene, &across, 0.5);
    assert!(l.label, "{l:?}");
    assert_eq!(l.object.as_deref(), Some("obj_0"));
    assert!(
        (l.width.unwrap() - 0.05).abs() < 1e-3,
        "contact width {:?}",
        l.width
    );

    let off = Grasp {
        tip: [0.06 + 0.05, 0.0, 0.015],
        ..across
    };
    assert_eq!(
        label(&scene, &off, 0.5).failure,
        Some(LabelFailure::NoContact)
    );

    let in_table = Grasp {
        tip: [0.0, 0.0, -0.005],
        ..across
    };
    let l = label(&scene, &in_table, 0.5);
    assert_eq!(l.failure, Some(LabelFailure::Collision));
    let hit = l.collided.expect("a collision says what it hits");
    assert_eq!(
        (hit.part.as_str(), hit.body),
        ("finger", None),
        "the fingers are in the table"
    );
    assert!(
        (hit.depth - 0.005).abs() < 5e-4,
        "the fingertips are 5 mm into the table, measured {}",
        hit.depth
    );

    // Along the long side the box is 12 cm: the open fingers (8 cm) land on it.
    let along = Grasp {
        closing: [1.0, 0.0, 0.0],
        opening: 0.08,
        ..across
    };
    let l = label(&scene, &along, 0.5);
    assert_eq!(l.failure, Some(LabelFailure::Collision));
    let hit = l.collided.expect("a collision says what it hits");
    assert_eq!(
        (hit.part.as_str(), hit.body.as_deref()),
        ("finger", Some("obj_0")),
        "the fingers land on the box"
    );
    assert!(
        hit.depth >= 0.01,
        "the fingers land 25 mm into the box, measured {}",
        hit.depth
    );
}

#[test]
fn off_axis_grip_on_a_cylinder_is_not_antipodal() {
    let scene = scene_with(
        Primitive::Cylinder {
            radius: 0.025,
            half_height: 0.04,
        },
        0.04,
    );
    let centred = Grasp {
        tip: [0.0, 0.0, 0.055],
        approach: DOWN,
        closing: [1.0, 0.0, 0.0],
        opening: 0.08,
    };
    let l = label(&scene, &centred, 0.5);
    assert!(l.label && (l.width.unwrap() - 0.05).abs() < 1e-3, "{l:?}");
    // The finger pads (2 cm wide) span y = 0.02-0.04: first contact at y = 0.02,
    // normal asin(0.02 / 0.025) = 53 degrees off the closing line.
    let off = Grasp {
        tip: [0.0, 0.03, 0.055],
        ..centred
    };
    let l = label(&scene, &off, 0.5);
    assert_eq!(l.failure, Some(LabelFailure::NotAntipodal), "{l:?}");
    assert!(
        (l.width.unwrap() - 0.03).abs() < 2e-3,
        "chord {:?}",
        l.width
    );
    // With mu = 1.5 (cone 56 degrees) the same grip is antipodal.
    assert!(label(&scene, &off, 1.5).label);
}
