//! `mj_step` of a scene with 10 free objects resting on a table (2 ms step,
//! elliptic friction cones), after they have settled.

use criterion::{Criterion, criterion_group, criterion_main};
use edgegrasp::sim::mujoco::{Data, Model};

fn ten_objects_on_a_table() -> String {
    let mut bodies = String::new();
    for i in 0..10 {
        let (x, y) = (-0.2 + 0.1 * (i % 5) as f64, -0.08 + 0.16 * (i / 5) as f64);
        let geom = match i % 3 {
            0 => r#"<geom type="box" size=".03 .02 .025" mass=".1"/>"#,
            1 => r#"<geom type="cylinder" size=".025 .03" mass=".1"/>"#,
            _ => r#"<geom type="capsule" size=".015 .03" euler="90 0 0" mass=".05"/>"#,
        };
        bodies.push_str(&format!(
            r#"<body pos="{x} {y} .82"><freejoint/>{geom}</body>"#
        ));
    }
    format!(
        r#"<mujoco><option timestep="0.002" cone="elliptic"/><default><geom condim="4"/></default>
        <worldbody><geom type="plane" size="2 2 .1"/><geom name="table" type="box" pos="0 0 .375" size=".4 .3 .375"/>
        {bodies}</worldbody></mujoco>"#
    )
}

fn step(c: &mut Criterion) {
    let model = Model::from_xml_str(&ten_objects_on_a_table()).unwrap();
    let mut data = Data::new(&model).unwrap();
    data.step_for(1.0).expect("settles");
    let contacts = data.contacts().len();
    c.bench_function(
        &format!("mj_step_10_objects_on_table_{contacts}_contacts"),
        |b| b.iter(|| data.step().unwrap()),
    );
}

criterion_group!(benches, step);
criterion_main!(benches);
