//! The occlusion filter (criterion 2): a small box whose handle is clear
//! locally (a free gap on both sides) but with a tall box beside it, where the
//! palm would pass on the way down: the filter rejects the handle. With the
//! tall box moved away, the same handle is accepted.

mod common;

use nalgebra::{Point3, Vector3};

const SMALL: &str = r#"<body name="small" pos="0 0 .015"><geom type="box" size=".06 .02 .015" rgba=".8 .2 .1 1"/></body>"#;

/// The valid or rejected candidates on the small box's top face that close across its short side.
fn small_box_handles(tall_y: f64) -> Vec<edgegrasp::detector::Candidate> {
    // The tall box stands beside the small one along its closing axis (+y),
    // beyond the fingers' gap but inside the palm's 20 cm width.
    let tall = format!(
        r#"<body name="tall" pos="0 {tall_y} .09"><geom type="box" size=".08 .02 .09" rgba=".2 .6 .3 1"/></body>"#
    );
    let cam = common::camera_looking_down([0.0, 0.02, 0.03], 0.6, 0.0);
    let (view, _, detection) = common::detect_scene(&format!("{SMALL}{tall}"), &cam);
    let camera_from_world = view.frame.world_from_camera.unwrap().inverse();
    let top = (camera_from_world * Point3::new(0.0, 0.0, 0.03)).coords;
    let across = camera_from_world.rotation * Vector3::y();
    detection
        .candidates
        .into_iter()
        .filter(|c| {
            (Vector3::from(c.center) - top).norm() < 0.05
                && Vector3::from(c.closing).dot(&across).abs() > 0.95
        })
        .collect()
}

#[test]
fn tall_neighbour_in_the_palms_path_rejects_the_handle() {
    let near = small_box_handles(0.085);
    assert!(!near.is_empty(), "no hypothesis across the small box");
    for c in &near {
        assert!(c.pass_gap, "the local gap is free");
        assert!(
            !c.pass_occlusion,
            "handle at {:?} should be occluded ({} points in path)",
            c.center, c.points_in_path
        );
        assert!(c.rank.is_none());
    }
    let far = small_box_handles(0.35);
    assert!(!far.is_empty());
    assert!(
        far.iter().all(|c| c.pass_occlusion),
        "{:?}",
        far.iter().map(|c| c.points_in_path).collect::<Vec<_>>()
    );
    assert!(
        far.iter().any(|c| c.rank.is_some()),
        "with the tall box away the handle is valid"
    );
}
