//! The Pas & Platt baseline on rendered frames: its hand search places the
//! hand only where it meets no point and stays above the table, across what
//! fits the opening and never along what does not; sampling is seeded; with
//! two views fused (as Pas & Platt's experiments had) its antipodal test
//! holds what one view cannot.

mod common;

use edgegrasp::baselines::pas_platt::{PasPlatt, PasPlattConfig, PasPlattDetection};
use edgegrasp::detector::Candidate;
use edgegrasp::gripper::GripperModel;
use nalgebra::{Isometry3, Point3, Vector3};

fn detect(body: &str, config: PasPlattConfig) -> (PasPlattDetection, Isometry3<f64>) {
    let cam = common::camera_looking_down([0.0, 0.0, 0.02], 0.6, 15.0);
    let view = common::render_xml(&common::world(640, 480, body, &cam.xml("cam")), "cam");
    let d = PasPlatt::new(config, GripperModel::franka_hand()).detect(&view.frame);
    (d, view.frame.world_from_camera.unwrap())
}

/// How far inside a finger a missed point may lie: one grid step of the search.
const INSET: f64 = 0.0035;

const BOX: &str =
    r#"<body pos="0 0 .015"><geom type="box" size=".05 .02 .015" rgba=".8 .3 .2 1"/></body>"#;

/// Local coordinates (approach, closing, vertical) of a camera-frame point.
fn local(c: &Candidate, p: Vector3<f64>) -> Vector3<f64> {
    let (a, b) = (Vector3::from(c.approach), Vector3::from(c.closing));
    let v = a.cross(&b);
    let d = p - Vector3::from(c.center);
    Vector3::new(d.dot(&a), d.dot(&b), d.dot(&v))
}

#[test]
fn hands_go_across_the_box_never_along_it_never_into_a_point_or_the_table() {
    let (d, pose) = detect(BOX, PasPlattConfig::default());
    let hand = GripperModel::franka_hand();
    let world = |v: [f64; 3]| pose.rotation * Vector3::from(v);
    let on_box = |c: &Candidate| {
        let p = pose * Point3::from(Vector3::from(c.center));
        p.x.abs() < 0.05 && p.y.abs() < 0.025 && p.z > 0.02
    };
    let top_down: Vec<&Candidate> = d
        .candidates
        .iter()
        .filter(|c| on_box(c) && world(c.approach).z < -0.9)
        .collect();
    assert!(
        top_down.iter().any(|c| world(c.closing).y.abs() > 0.9),
        "no hand across the box's 4 cm side"
    );
    // Along the normal no hand goes along the 10 cm side. (A hand turned
    // 22.5 deg can: one finger then passes through the box's end, which this
    // view never sees. Pas & Platt take unseen space as free, as GPD does;
    // its ISRR 2015 experiments fused two views.)
    assert!(
        top_down
            .iter()
            .filter(|c| world(c.approach).z < -0.97)
            .all(|c| world(c.closing).x.abs() < 0.9),
        "a hand along the box's 10 cm side, wider than the 8 cm opening"
    );
    let (t, w, l) = (hand.finger_thickness, hand.finger_width, hand.finger_length);
    let open = hand.max_opening / 2.0;
    for c in &d.candidates {
        // The fingertips, at every corner of both fingers, stay above the table.
        let tip = Vector3::from(c.center) + Vector3::from(c.approach) * c.grasp_depth;
        let (b, v) = (
            Vector3::from(c.closing),
            Vector3::from(c.approach).cross(&Vector3::from(c.closing)),
        );
        for y in [-open - t, -open, open, open + t] {
            for z in [-w / 2.0, w / 2.0] {
                let corner = pose * Point3::from(tip + b * y + v * z);
                assert!(
                    corner.z > -1e-3,
                    "hypothesis {}: a fingertip at z = {:.4}",
                    c.id,
                    corner.z
                );
            }
        }
        // No point of the cloud inside either finger, more than the search's
        // grid step (3 mm on the surface, 3.4 mm at this range) in from its faces.
        let points = (0..d.cloud.len()).map(|i| d.cloud.point(i));
        let inside = points.filter(|p| p.z.is_finite()).any(|p| {
            let q = local(c, p.cast::<f64>());
            let lateral = q.y.abs();
            q.x < c.grasp_depth - INSET
                && q.x > c.grasp_depth - l + INSET
                && lateral > open + INSET
                && lateral < open + t - INSET
                && q.z.abs() < w / 2.0 - INSET
        });
        assert!(!inside, "hypothesis {}: a point inside a finger", c.id);
    }
}

#[test]
fn a_lying_cylinder_is_taken_across_its_axis() {
    let body = r#"<body pos="0 0 .02" euler="0 90 0"><geom type="cylinder" size=".02 .06" rgba=".2 .5 .8 1"/></body>"#;
    let (d, pose) = detect(body, PasPlattConfig::default());
    let on_it: Vec<&Candidate> = d
        .candidates
        .iter()
        .filter(|c| {
            let p = pose * Point3::from(Vector3::from(c.center));
            p.x.abs() < 0.06 && p.y.abs() < 0.025 && p.z > 0.02
        })
        .collect();
    assert!(!on_it.is_empty(), "no hand on the cylinder");
    for c in &on_it {
        let closing = pose.rotation * Vector3::from(c.closing);
        assert!(
            closing.x.abs() < 0.35,
            "hypothesis {} closes along the axis: {closing:?}",
            c.id
        );
    }
}

#[test]
fn the_same_seed_gives_the_same_hypotheses_another_seed_another_sample() {
    let seeded = |seed| PasPlattConfig {
        seed,
        ..Default::default()
    };
    let (a, _) = detect(BOX, seeded(1));
    let (b, _) = detect(BOX, seeded(1));
    assert_eq!(a.candidates, b.candidates);
    let (c, _) = detect(BOX, seeded(2));
    let samples = |d: &PasPlattDetection| {
        let mut s: Vec<u32> = d.candidates.iter().map(|c| c.segment).collect();
        s.sort();
        s.dedup();
        s
    };
    assert!(!samples(&a).is_empty());
    assert_ne!(samples(&a), samples(&c));
}

/// The box or cylinder seen from two sides, tilted 45 deg from vertical
/// towards -y and towards +y (Pas & Platt's experiments fused two views):
/// the first view's frame and the baseline on both.
fn detect_two_views(body: &str) -> (PasPlattDetection, Isometry3<f64>) {
    let (s, c) = 45f64.to_radians().sin_cos();
    let near = common::camera_looking_down([0.0, 0.0, 0.02], 0.6, 45.0);
    let far = common::TestCamera::new(
        [0.0, 0.6 * s, 0.02 + 0.6 * c],
        [-1.0, 0.0, 0.0],
        [0.0, -c, s],
        common::KINECT_FOVY_DEG,
        640,
        480,
    );
    let cameras = format!("{}{}", near.xml("near"), far.xml("far"));
    let xml = common::world(640, 480, body, &cameras);
    let (a, b) = (
        common::render_xml(&xml, "near"),
        common::render_xml(&xml, "far"),
    );
    let d = PasPlatt::new(PasPlattConfig::default(), GripperModel::franka_hand())
        .detect_views(&a.frame, &[b.frame])
        .expect("both views have poses");
    (d, a.frame.world_from_camera.unwrap())
}

/// Antipodal (stage 2) hands from above, their closing axes in the world.
fn antipodal_from_above(d: &PasPlattDetection, pose: &Isometry3<f64>) -> Vec<Vector3<f64>> {
    d.candidates
        .iter()
        .filter(|c| c.pass_parallel && (pose.rotation * Vector3::from(c.approach)).z < -0.9)
        .map(|c| pose.rotation * Vector3::from(c.closing))
        .collect()
}

#[test]
fn two_views_hold_the_box_antipodally_across_its_short_side_one_view_cannot() {
    let (d, pose) = detect_two_views(BOX);
    let across = antipodal_from_above(&d, &pose);
    assert!(
        across.iter().filter(|a| a.y.abs() > 0.9).count() >= 3,
        "fewer than 3 antipodal hands across the 4 cm side: {across:?}"
    );
    assert!(
        across.iter().all(|a| a.x.abs() < 0.5),
        "an antipodal hand along the 10 cm side: {across:?}"
    );
    for c in d.candidates.iter().filter(|c| c.pass_parallel) {
        let tip = Vector3::from(c.center) + Vector3::from(c.approach) * c.grasp_depth;
        assert!(
            (pose * Point3::from(tip)).z > -1e-3,
            "an antipodal hand in the table"
        );
    }
    // From one side the box's far face is never seen: opposite faces cannot
    // both face one camera, so no grasp is fully antipodal.
    let (one, _) = detect(BOX, PasPlattConfig::default());
    assert!(
        one.candidates
            .iter()
            .any(|c| c.rejected.as_deref() == Some("antipodal: half (one side only)"))
    );
    assert!(!one.candidates.iter().any(|c| c.pass_parallel));
}

#[test]
fn two_views_hold_the_lying_cylinder_antipodally_across_its_axis() {
    let body = r#"<body pos="0 0 .02" euler="0 90 0"><geom type="cylinder" size=".02 .06" rgba=".2 .5 .8 1"/></body>"#;
    let (d, pose) = detect_two_views(body);
    let across = antipodal_from_above(&d, &pose);
    assert!(
        !across.is_empty(),
        "no antipodal hand from above on the cylinder"
    );
    assert!(
        across.iter().all(|a| a.x.abs() < 0.35),
        "an antipodal hand along the axis: {across:?}"
    );
}
