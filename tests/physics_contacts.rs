//! Physical fact: a box at rest on the ground is held up by its weight. The
//! contact iterator's normal forces sum to m g, the normals point up, and the
//! box settles on the ground without sinking into it.

mod common;

use edgegrasp::sim::mujoco::{Data, Model, ObjectKind};

#[test]
fn resting_box_contact_forces_balance_its_weight() {
    let mass = 0.4;
    let bodies = format!(
        r#"<body name="box" pos="0 0 .03"><freejoint/><geom name="box" type="box" size=".05 .04 .02" mass="{mass}"/></body>"#
    );
    let model = Model::from_xml_str(&common::world(64, 48, &bodies, "")).unwrap();
    let mut data = Data::new(&model).unwrap();
    data.step_for(1.0).expect("a stable settle");
    let box_geom = model.id(ObjectKind::Geom, "box").unwrap();
    let ground = model.id(ObjectKind::Geom, "ground").unwrap();
    let contacts: Vec<_> = data.contacts().collect();
    assert!(
        contacts.len() >= 4,
        "a box face on a plane makes 4 corner contacts, got {}",
        contacts.len()
    );
    let mut total = 0.0;
    for c in &contacts {
        assert_eq!(
            (c.geom1.min(c.geom2), c.geom1.max(c.geom2)),
            (ground.min(box_geom), ground.max(box_geom))
        );
        assert!(
            c.normal[2].abs() > 0.999,
            "normal {:?} is not vertical",
            c.normal
        );
        assert!(c.dist > -2e-3, "penetration {:.2} mm", -c.dist * 1e3);
        total += c.normal_force;
    }
    let weight = mass * 9.81;
    assert!(
        (total - weight).abs() < 0.01 * weight,
        "contact forces {total:.4} N, weight {weight:.4} N"
    );
    let body = model.id(ObjectKind::Body, "box").unwrap();
    assert!(
        (data.body_pos(body)[2] - 0.02).abs() < 2e-3,
        "box rests at z = {}",
        data.body_pos(body)[2]
    );
    assert!(
        data.qvel().iter().all(|v| v.abs() < 1e-3),
        "box still moving: {:?}",
        data.qvel()
    );
}

#[test]
fn same_inputs_give_the_same_trajectory() {
    let bodies = r#"<body pos="0 0 .2" euler="30 40 10"><freejoint/><geom type="box" size=".05 .04 .02"/></body>
        <body pos=".02 0 .35"><freejoint/><geom type="capsule" size=".02 .04"/></body>"#;
    let model = Model::from_xml_str(&common::world(64, 48, bodies, "")).unwrap();
    let run = || {
        let mut data = Data::new(&model).unwrap();
        data.step_for(0.5).unwrap();
        data.qpos().to_vec()
    };
    let (a, b) = (run(), run());
    assert!(
        a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
        "trajectories differ"
    );
}
