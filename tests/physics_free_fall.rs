//! Physical fact: a free body falls as z0 - g t^2 / 2. With RK4 that holds to
//! well under 1 mm; MuJoCo 2.2's default Euler is first order and is off by
//! exactly g t dt / 2 (it advances the position with the velocity of the
//! start of the step), which pins down both the integrator and the time step.

use edgegrasp::sim::mujoco::{Data, Model, ObjectKind};

fn fall(integrator: &str, timestep: f64, duration: f64) -> (f64, f64) {
    let xml = format!(
        r#"<mujoco><option timestep="{timestep}" integrator="{integrator}" gravity="0 0 -9.81"/>
        <worldbody><body name="ball" pos="0 0 2"><freejoint/><geom type="sphere" size=".05" mass="1"/></body></worldbody></mujoco>"#
    );
    let model = Model::from_xml_str(&xml).unwrap();
    let mut data = Data::new(&model).unwrap();
    data.step_for(duration).expect("no MuJoCo warning");
    let ball = model.id(ObjectKind::Body, "ball").unwrap();
    (data.time(), data.body_pos(ball)[2])
}

#[test]
fn rk4_free_fall_matches_the_parabola() {
    let (t, z) = fall("RK4", 0.002, 0.3);
    assert!((t - 0.3).abs() < 1e-9, "simulated {t} s");
    let expected = 2.0 - 9.81 * t * t / 2.0;
    assert!(
        (z - expected).abs() < 1e-3,
        "z = {z:.6}, expected {expected:.6}"
    );
}

#[test]
fn euler_free_fall_is_off_by_half_a_step() {
    let dt = 0.002;
    let (t, z) = fall("Euler", dt, 0.3);
    // x_{n+1} = x_n + v_n dt with v_n = -g n dt sums to z0 - g t^2/2 + g t dt/2.
    let expected = 2.0 - 9.81 * t * t / 2.0 + 9.81 * t * dt / 2.0;
    assert!(
        (z - expected).abs() < 1e-6,
        "z = {z:.6}, expected {expected:.6}"
    );
}

/// `Model::set_timestep` (settling's coarse phase) takes effect in the next
/// `Data`: compiled at 2 ms and set to 4 ms, the Euler fall is off by the
/// half step of 4 ms, 2.9 mm more than at 2 ms; a step that is not positive
/// is refused.
#[test]
fn a_time_step_set_after_compiling_is_the_one_stepped() {
    let xml = r#"<mujoco><option timestep="0.002" integrator="Euler" gravity="0 0 -9.81"/>
        <worldbody><body name="ball" pos="0 0 2"><freejoint/><geom type="sphere" size=".05" mass="1"/></body></worldbody></mujoco>"#;
    let mut model = Model::from_xml_str(xml).unwrap();
    for bad in [0.0, -0.004, f64::NAN, f64::INFINITY] {
        assert!(model.set_timestep(bad).is_err(), "accepted {bad}");
    }
    assert_eq!(model.timestep(), 0.002);
    let dt = 0.004;
    model.set_timestep(dt).unwrap();
    assert_eq!(model.timestep(), dt);
    let mut data = Data::new(&model).unwrap();
    data.step_for(0.3).unwrap();
    let t = data.time();
    let z = data.body_pos(model.id(ObjectKind::Body, "ball").unwrap())[2];
    let expected = 2.0 - 9.81 * t * t / 2.0 + 9.81 * t * dt / 2.0;
    assert!((t - 0.3).abs() < 1e-9, "simulated {t} s");
    assert!(
        (z - expected).abs() < 1e-6,
        "z = {z:.6}, expected {expected:.6}"
    );
}
