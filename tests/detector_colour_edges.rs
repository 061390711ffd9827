//! Colour and depth edges complement each other. A box the colour of the
//! table has no colour edge at its border, yet its boundary lines come from
//! its depth edges. A box striped along its length has colour edges inside
//! its top face, parallel to the true border, yet the boundary lines lie on
//! its outer long edges: only points of the segment's border can become E_v.

mod common;

const HALF: [f64; 3] = [0.07, 0.024, 0.015];

/// Long top edges of an axis-aligned box centred at the origin, in the image.
fn long_edges(cam: &common::TestCamera) -> [((f64, f64), (f64, f64)); 2] {
    let z = 2.0 * HALF[2];
    [1.0, -1.0].map(|s| {
        let a = nalgebra::Vector3::new(-HALF[0], s * HALF[1], z);
        let b = nalgebra::Vector3::new(HALF[0], s * HALF[1], z);
        (cam.project(a), cam.project(b))
    })
}

fn assert_lines_on_long_edges(c: &edgegrasp::detector::Candidate, cam: &common::TestCamera) {
    let [plus, minus] = c.lines.expect("both boundary lines");
    let edges = long_edges(cam);
    for line in [plus, minus] {
        let worst = [line.start, line.end]
            .iter()
            .map(|&p| {
                edges
                    .iter()
                    .map(|e| common::distance_to_line(p, e.0, e.1))
                    .fold(f64::MAX, f64::min)
            })
            .fold(0.0, f64::max);
        assert!(
            worst <= 2.0,
            "line {line:?} is {worst:.1} px from the long edges"
        );
    }
    let (d_plus, d_minus) = (
        common::distance_to_line(plus.point, edges[0].0, edges[0].1),
        common::distance_to_line(minus.point, edges[0].0, edges[0].1),
    );
    assert!(
        (d_plus <= 2.0) != (d_minus <= 2.0),
        "both lines on one edge"
    );
}

#[test]
fn table_coloured_box_gets_its_lines_from_depth_edges() {
    let body = format!(
        r#"<body pos="0 0 {}"><geom type="box" size="{} {} {}" rgba=".5 .5 .5 1"/></body>"#,
        HALF[2], HALF[0], HALF[1], HALF[2]
    );
    let cam = common::camera_looking_down([0.03, -0.02, 0.03], 0.55, 0.0);
    let (_, detector, detection) = common::detect_scene(&body, &cam);
    assert!(
        detection.edges.color.iter().all(|&e| !e),
        "the box must show no colour edge at all"
    );
    let top = detection
        .handles()
        .next()
        .expect("a valid handle on the grey box");
    assert!(
        top.kept_points
            .iter()
            .all(|&n| n >= detector.config.min_line_points)
    );
    assert_lines_on_long_edges(top, &cam);
}

#[test]
fn stripes_inside_a_face_do_not_become_boundary_lines() {
    // Three stripes along the box's length: red, white, red.
    let stripe = HALF[1] / 3.0;
    let geoms: String = [(-2.0, ".8 .1 .1"), (0.0, ".95 .95 .95"), (2.0, ".8 .1 .1")]
        .iter()
        .map(|(k, rgba)| {
            format!(
                r#"<geom type="box" pos="0 {} 0" size="{} {stripe} {}" rgba="{rgba} 1"/>"#,
                k * stripe,
                HALF[0],
                HALF[2]
            )
        })
        .collect();
    let body = format!(r#"<body pos="0 0 {}">{geoms}</body>"#, HALF[2]);
    let cam = common::camera_looking_down([0.03, -0.02, 0.03], 0.55, 0.0);
    let (_, _, detection) = common::detect_scene(&body, &cam);
    // The stripes do make colour edges inside the top face ...
    let inner: Vec<(f64, f64)> = [1.0, -1.0]
        .iter()
        .map(|s| cam.project(nalgebra::Vector3::new(0.0, s * stripe, 2.0 * HALF[2])))
        .collect();
    for (u, v) in inner {
        let near = (-2i64..=2).any(|d| {
            detection.edges.color[(v.round() as i64 + d) as usize * 640 + u.round() as usize]
        });
        assert!(
            near,
            "no Canny edge on the stripe border near ({u:.0}, {v:.0})"
        );
    }
    // ... but the handle's lines are the box's outer long edges.
    let top = detection
        .handles()
        .next()
        .expect("a valid handle on the striped box");
    assert_lines_on_long_edges(top, &cam);
}
