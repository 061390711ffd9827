//! Physical fact: a box of known size and pose images as the pinhole model
//! says. Its silhouette is the projection of its corners (1 px), its top
//! face lies at the known depth (1 mm), every depth pixel on it back-projects
//! onto one of its faces (2 mm), and it shows the colour it was given.

mod common;

use common::TestCamera;
use nalgebra::{Rotation3, Vector3};

const W: u32 = 320;
const H: u32 = 240;
const HALF: [f64; 3] = [0.06, 0.03, 0.02];
const CENTER: [f64; 3] = [0.05, -0.02, 0.02];
const YAW_DEG: f64 = 30.0;
const RGB: [u8; 3] = [204, 51, 26]; // rgba .8 .2 .1 under a white ambient light

fn box_rotation() -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), YAW_DEG.to_radians())
}

fn scene(cameras: &str) -> String {
    let body = format!(
        r#"<body name="box" pos="{} {} {}" euler="0 0 {YAW_DEG}"><geom type="box" size="{} {} {}" rgba=".8 .2 .1 1"/></body>"#,
        CENTER[0], CENTER[1], CENTER[2], HALF[0], HALF[1], HALF[2]
    );
    common::world(W, H, &body, cameras)
}

/// Signed distance from a world point to the box surface (negative inside).
fn box_sdf(world: Vector3<f64>) -> f64 {
    let local = box_rotation().inverse() * (world - Vector3::from(CENTER));
    let q = local.abs() - Vector3::from(HALF);
    q.map(|c| c.max(0.0)).norm() + q.max().min(0.0)
}

fn top_camera() -> TestCamera {
    TestCamera::new(
        [CENTER[0], CENTER[1], 0.6],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        45.0,
        W,
        H,
    )
}

fn oblique_camera() -> TestCamera {
    TestCamera::new(
        [0.05, -0.45, 0.45],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 1.0],
        45.0,
        W,
        H,
    )
}

/// Convex hull of 2-D points, counter-clockwise (Andrew's monotone chain).
fn convex_hull(mut pts: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    pts.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut hull: Vec<(f64, f64)> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &(f64, f64)>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

/// Whether p is inside a counter-clockwise convex polygon, and its distance to the outline.
fn inside_and_distance(hull: &[(f64, f64)], p: (f64, f64)) -> (bool, f64) {
    let mut inside = true;
    let mut dist = f64::MAX;
    for i in 0..hull.len() {
        let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
        let (ex, ey) = (b.0 - a.0, b.1 - a.1);
        if ex * (p.1 - a.1) - ey * (p.0 - a.0) < 0.0 {
            inside = false;
        }
        let t = (((p.0 - a.0) * ex + (p.1 - a.1) * ey) / (ex * ex + ey * ey)).clamp(0.0, 1.0);
        dist = dist.min((p.0 - a.0 - t * ex).hypot(p.1 - a.1 - t * ey));
    }
    (inside, dist)
}

#[test]
fn silhouette_matches_the_projected_box_within_a_pixel() {
    for (name, cam) in [("top", top_camera()), ("oblique", oblique_camera())] {
        let view = common::render_xml(&scene(&cam.xml("cam")), "cam");
        let corners: Vec<(f64, f64)> = (0..8)
            .map(|i| {
                let sign = |bit: usize| if i >> bit & 1 == 1 { 1.0 } else { -1.0 };
                let local = Vector3::new(sign(0) * HALF[0], sign(1) * HALF[1], sign(2) * HALF[2]);
                cam.project(box_rotation() * local + Vector3::from(CENTER))
            })
            .collect();
        let outline = convex_hull(corners);
        let mut covered = 0;
        for v in 0..H {
            for u in 0..W {
                let on_box = view.segmentation[(v * W + u) as usize] == 1;
                covered += usize::from(on_box);
                let (inside, dist) = inside_and_distance(&outline, (u as f64, v as f64));
                assert!(
                    on_box == inside || dist <= 1.0,
                    "{name}: pixel ({u}, {v}) is {} the box but {dist:.2} px from the projected outline",
                    if on_box { "on" } else { "off" }
                );
            }
        }
        assert!(covered > 500, "{name}: box covers only {covered} px");
    }
}

#[test]
fn top_face_has_the_known_depth_and_colour() {
    let cam = top_camera();
    let view = common::render_xml(&scene(&cam.xml("cam")), "cam");
    let top_z = CENTER[2] + HALF[2];
    let mut inside = 0;
    for v in 0..H {
        for u in 0..W {
            let ray = cam.ray(u as f64, v as f64);
            let hit = cam.pos + ray * ((top_z - cam.pos.z) / ray.z);
            let local = box_rotation().inverse() * (hit - Vector3::from(CENTER));
            // Stay 2 mm inside the face's border, clear of edge pixels.
            if local.x.abs() > HALF[0] - 0.002 || local.y.abs() > HALF[1] - 0.002 {
                continue;
            }
            inside += 1;
            let depth = view.frame.depth_at(u, v).expect("depth on the box") as f64;
            assert!(
                (depth - (cam.pos.z - top_z)).abs() < 1e-3,
                "({u}, {v}): depth {depth}"
            );
            assert_eq!(
                view.segmentation[(v * W + u) as usize],
                1,
                "({u}, {v}) not labelled as the box"
            );
            let rgb = view.frame.color_at(u, v);
            assert!(
                rgb.iter().zip(RGB).all(|(&a, b)| a.abs_diff(b) <= 1),
                "({u}, {v}): colour {rgb:?}, given {RGB:?}"
            );
        }
    }
    // 0.12 m x 0.06 m at 0.56 m with f = 290 px: about 1900 px.
    assert!(inside > 1500, "only {inside} px on the top face");
}

#[test]
fn box_depth_points_lie_on_its_faces() {
    let cam = oblique_camera();
    let view = common::render_xml(&scene(&cam.xml("cam")), "cam");
    let pose = view.frame.world_from_camera.unwrap();
    let mut on_box = 0;
    for v in 0..H {
        for u in 0..W {
            if view.segmentation[(v * W + u) as usize] != 1 {
                continue;
            }
            on_box += 1;
            let z = view.frame.depth_at(u, v).expect("depth on the box") as f64;
            let world = pose * view.frame.intrinsics.back_project(u as f64, v as f64, z);
            let d = box_sdf(world.coords);
            assert!(
                d.abs() < 2e-3,
                "({u}, {v}) back-projects {:.2} mm off the box",
                d * 1e3
            );
        }
    }
    assert!(on_box > 500, "box covers only {on_box} px");
}
