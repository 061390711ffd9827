//! Physical facts of the generated gripper: commanded shut on a box, each
//! finger squeezes with its force limit (within 10 %) and the fingers stop at
//! the box's faces (2 mm); lifted by its mocap base, it carries the box up.

mod common;

use edgegrasp::gripper::GripperModel;
use edgegrasp::sim::mujoco::{Data, Model, ObjectKind};

fn scene(hand: &GripperModel, box_half_width: f64) -> String {
    let g = hand.to_mjcf([0.0, 0.0, 0.3]);
    format!(
        r#"<mujoco><option timestep="0.002" cone="elliptic" impratio="10"/>
        <worldbody><geom name="table" type="plane" size="1 1 .1" friction="1 0.01 0.001"/>
          <body name="box" pos="0 0 .03"><freejoint/><geom name="box" type="box" size="{box_half_width} .04 .03" mass=".2" friction="1 0.01 0.001" condim="4"/></body>
          {}
        </worldbody>
        <actuator>{}</actuator><equality>{}</equality></mujoco>"#,
        g.worldbody, g.actuator, g.equality
    )
}

#[test]
fn fingers_squeeze_with_their_force_limit_and_lift_the_box() {
    for hand in [GripperModel::franka_hand(), GripperModel::robotiq_2f85()] {
        let half = 0.025;
        let model = Model::from_xml_str(&scene(&hand, half)).unwrap();
        let mut data = Data::new(&model).unwrap();
        let mocap = model
            .body_mocap(model.id(ObjectKind::Body, "gripper_mocap").unwrap())
            .unwrap();
        let act = [
            model.id(ObjectKind::Actuator, "gripper_plus").unwrap(),
            model.id(ObjectKind::Actuator, "gripper_minus").unwrap(),
        ];
        // Open, lower the fingertips to 1.5 cm above the table around the box, then close.
        for a in act {
            data.ctrl_mut()[a] = hand.max_opening / 2.0;
        }
        data.step_for(0.3).unwrap();
        let tip_z = 0.015;
        data.set_mocap_pos(mocap, [0.0, 0.0, tip_z + hand.finger_length]);
        data.step_for(0.5).unwrap();
        for a in act {
            data.ctrl_mut()[a] = 0.0;
        }
        data.step_for(0.6).unwrap();

        let pads = [
            model.id(ObjectKind::Geom, "gripper_pad_plus").unwrap(),
            model.id(ObjectKind::Geom, "gripper_pad_minus").unwrap(),
        ];
        let box_geom = model.id(ObjectKind::Geom, "box").unwrap();
        for pad in pads {
            let force: f64 = data
                .contacts()
                .filter(|c| {
                    (c.geom1 == pad && c.geom2 == box_geom)
                        || (c.geom2 == pad && c.geom1 == box_geom)
                })
                .map(|c| c.normal_force)
                .sum();
            assert!(
                (force - hand.finger_force).abs() < 0.1 * hand.finger_force,
                "{}: pad squeezes {force:.1} N, limit {} N",
                hand.name,
                hand.finger_force
            );
        }
        // The fingers stop at the box's faces: their gap is the box's width
        // (the box may slide sideways while they close).
        let q = |joint: &str| {
            data.qpos()[model.joint_qpos_address(model.id(ObjectKind::Joint, joint).unwrap())]
        };
        let gap = q("gripper_slide_plus") + q("gripper_slide_minus");
        assert!(
            (gap - 2.0 * half).abs() < 2e-3,
            "{}: fingers {gap:.4} m apart, box {} m wide",
            hand.name,
            2.0 * half
        );
        let body = model.id(ObjectKind::Body, "box").unwrap();
        let z0 = data.body_pos(body)[2];
        for k in 1..=100 {
            data.set_mocap_pos(
                mocap,
                [0.0, 0.0, tip_z + hand.finger_length + 0.001 * k as f64],
            );
            data.step_for(0.01).unwrap();
        }
        data.step_for(0.5).unwrap();
        let lifted = data.body_pos(body)[2] - z0;
        assert!(
            (lifted - 0.1).abs() < 0.01,
            "{}: box rose {lifted:.3} m of 0.1",
            hand.name
        );
    }
}
