//! Shared helpers for the integration tests: inline MJCF and image readers.
#![allow(dead_code)]

use edgegrasp::sim::mujoco::{Data, Model, RenderOptions, Renderer};
use edgegrasp::sim::{CameraView, render_camera};

/// A world with a large grey ground plane at z = 0, explicit clip planes and
/// a purely ambient white headlight, so that every surface renders in exactly
/// the colour it was given.
pub fn world(width: u32, height: u32, bodies: &str, cameras: &str) -> String {
    format!(
        r#"<mujoco>
  <statistic extent="1" center="0 0 0"/>
  <visual>
    <global offwidth="{width}" offheight="{height}"/>
    <map znear="0.01" zfar="50"/>
    <headlight ambient="1 1 1" diffuse="0 0 0" specular="0 0 0"/>
  </visual>
  <asset>
    <material name="flat" emission="0" specular="0" shininess="0" reflectance="0"/>
  </asset>
  <worldbody>
    <geom name="ground" type="plane" size="20 20 .1" rgba=".5 .5 .5 1"/>
    {bodies}
    {cameras}
  </worldbody>
</mujoco>"#
    )
}

/// Renders `camera` of an MJCF string once, in its reference configuration.
pub fn render_xml(xml: &str, camera: &str) -> CameraView {
    let model = Model::from_xml_str(xml).expect("model compiles");
    let mut data = Data::new(&model).expect("data");
    let mut renderer = Renderer::new(&model).expect("renderer");
    render_camera(&mut renderer, &mut data, camera, &RenderOptions::default()).expect("render")
}

/// Reads a 16-bit grey PNG.
pub fn read_u16_png(path: &std::path::Path) -> (u32, u32, Vec<u16>) {
    let img = image::open(path).expect("png").into_luma16();
    (img.width(), img.height(), img.into_raw())
}
