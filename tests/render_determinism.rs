//! Fact: rendering is a pure function of the state. Two renders of the same
//! state, by one renderer or by two, are bit-identical.

mod common;

use edgegrasp::sim::mujoco::{Data, Model, RenderOptions, Renderer};
use edgegrasp::sim::{CameraView, render_camera};

/// Colour, depth (bit for bit) and segmentation are the same.
fn assert_same(a: &CameraView, b: &CameraView, what: &str) {
    assert!(a.frame.color == b.frame.color, "{what}: colour differs");
    let same_depth = a
        .frame
        .depth
        .iter()
        .zip(&b.frame.depth)
        .all(|(x, y)| x.to_bits() == y.to_bits());
    assert!(same_depth, "{what}: depth differs");
    assert!(
        a.segmentation == b.segmentation,
        "{what}: segmentation differs"
    );
}

#[test]
fn same_state_renders_bit_identically() {
    let bodies = r#"
      <body pos="0 0 .03" euler="0 0 20"><freejoint/><geom type="box" size=".05 .02 .03" rgba=".8 .2 .1 1"/></body>
      <body pos=".08 .05 .04"><freejoint/><geom type="cylinder" size=".03 .04" rgba=".1 .3 .8 1"/></body>
      <body pos="-.07 .04 .02"><freejoint/><geom type="sphere" size=".02" rgba=".2 .7 .2 1"/></body>"#;
    let cam = r#"<camera name="cam" pos="0 -.4 .45" xyaxes="1 0 0 0 .75 .66" fovy="45"/>"#;
    let model = Model::from_xml_str(&common::world(200, 150, bodies, cam)).unwrap();
    let mut data = Data::new(&model).unwrap();
    data.step_for(0.2).expect("a stable settle");
    let options = RenderOptions {
        shadows: true,
        ..Default::default()
    };
    let mut first = Renderer::new(&model).unwrap();
    let a = render_camera(&mut first, &mut data, "cam", &options).unwrap();
    let b = render_camera(&mut first, &mut data, "cam", &options).unwrap();
    let mut second = Renderer::new(&model).unwrap();
    let c = render_camera(&mut second, &mut data, "cam", &options).unwrap();
    assert_same(&a, &b, "same renderer");
    assert_same(&a, &c, "second renderer");
    // The scene is not trivially empty: three bodies are in view.
    let mut bodies_seen: Vec<u32> = a.segmentation.clone();
    bodies_seen.sort_unstable();
    bodies_seen.dedup();
    assert_eq!(bodies_seen, vec![0, 1, 2, 3]);
}

/// Scenes are compiled without a shadow map (it was most of a renderer's
/// set-up): without shadows, a model with no map renders exactly what the
/// same model with MuJoCo's default map renders, and asking it for shadows
/// is refused.
#[test]
fn no_shadow_map_renders_the_same_and_refuses_shadows() {
    let bodies = r#"
      <body pos="0 0 .03" euler="0 0 20"><freejoint/><geom type="box" size=".05 .02 .03" rgba=".8 .2 .1 1"/></body>"#;
    let cam = r#"<camera name="cam" pos="0 -.4 .45" xyaxes="1 0 0 0 .75 .66" fovy="45"/>"#;
    let with_map = common::world(200, 150, bodies, cam);
    let without = with_map.replace("<visual>", "<visual>\n    <quality shadowsize=\"0\"/>");
    assert_ne!(with_map, without);
    let render = |xml: &str, shadows: bool| {
        let model = Model::from_xml_str(xml).unwrap();
        assert_eq!(model.shadow_map_size() == 0, xml == without);
        let mut data = Data::new(&model).unwrap();
        data.forward();
        let mut renderer = Renderer::new(&model).unwrap();
        let options = RenderOptions {
            shadows,
            ..Default::default()
        };
        render_camera(&mut renderer, &mut data, "cam", &options)
    };
    assert_same(
        &render(&with_map, false).unwrap(),
        &render(&without, false).unwrap(),
        "without a shadow map",
    );
    let refused = render(&without, true).unwrap_err().to_string();
    assert!(refused.contains("shadow map"), "{refused}");
}

/// A worker hands one GL context from scene to scene: a model rendered in
/// a context that rendered another model first comes out as from a fresh one.
#[test]
fn a_context_handed_on_renders_as_a_fresh_one() {
    use edgegrasp::sim::mujoco::OffscreenContext;
    let cam = r#"<camera name="cam" pos="0 -.4 .45" xyaxes="1 0 0 0 .75 .66" fovy="45"/>"#;
    let first = common::world(
        200,
        150,
        r#"<body pos="0 0 .03" euler="0 0 20"><freejoint/><geom type="box" size=".05 .02 .03" rgba=".8 .2 .1 1"/></body>"#,
        cam,
    );
    let second = common::world(
        160,
        120,
        r#"<body pos=".02 0 .04"><freejoint/><geom type="cylinder" size=".03 .04" rgba=".1 .3 .8 1"/></body>"#,
        cam,
    );
    let render = |xml: &str, context: Option<OffscreenContext>| {
        let model = Model::from_xml_str(xml).unwrap();
        let mut data = Data::new(&model).unwrap();
        data.forward();
        let mut renderer = match context {
            Some(c) => Renderer::in_context(&model, c).unwrap(),
            None => Renderer::new(&model).unwrap(),
        };
        let view =
            render_camera(&mut renderer, &mut data, "cam", &RenderOptions::default()).unwrap();
        (view, renderer.into_context().expect("the context back"))
    };
    let (fresh, _) = render(&first, None);
    let (other, context) = render(&second, None);
    assert_eq!(other.frame.width(), 160);
    let (handed, context) = render(&first, Some(context));
    let (again, _) = render(&second, Some(context));
    assert_same(&fresh, &handed, "first model");
    assert_same(&other, &again, "second model");
}
