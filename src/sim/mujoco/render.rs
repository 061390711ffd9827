//! `Renderer`: MuJoCo's off-screen renderer (`mjvScene` + `mjrContext`) on
//! its own GL context, reading back colour, depth and segmentation.

use super::gl::GlContext;
use super::{Data, Model, ffi};
use crate::error::{Error, Result};

/// What the renderer draws. A depth sensor sees no shadows, reflections or
/// sky, so they are off by default (and rendering is faster without them).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RenderOptions {
    /// Cast shadows (colour only; depth is unaffected). (default: false)
    pub shadows: bool,
    /// Draw reflective materials' mirror images. (default: false)
    pub reflections: bool,
    /// Draw the skybox texture behind the scene. (default: false)
    pub skybox: bool,
    /// Geom groups (0..6) the camera must not see, e.g. the gripper's. (default: none)
    pub hidden_groups: Vec<usize>,
    /// Also render the per-pixel body id. (default: true)
    pub segmentation: bool,
}

impl Default for RenderOptions {
    fn default() -> Self {
        RenderOptions {
            shadows: false,
            reflections: false,
            skybox: false,
            hidden_groups: Vec::new(),
            segmentation: true,
        }
    }
}

/// One camera's images, rows top to bottom.
#[derive(Clone, Debug, PartialEq)]
pub struct RenderedImages {
    pub width: u32,
    pub height: u32,
    /// RGB8, `3 * width * height` bytes.
    pub rgb: Vec<u8>,
    /// Distance along the optical axis (m); NaN where no surface was hit.
    pub depth: Vec<f32>,
    /// Body id seen at each pixel, 0 = world (also where nothing was hit);
    /// empty when segmentation was not asked for.
    pub segmentation: Vec<u32>,
}

/// An off-screen GL context a thread hands from one renderer to the next
/// ([`Renderer::in_context`], [`Renderer::into_context`]), so that a worker
/// rendering scene after scene makes one. Not `Send`: it belongs to the
/// thread that made it.
pub struct OffscreenContext(GlContext);

impl OffscreenContext {
    pub fn new() -> Result<OffscreenContext> {
        super::init()?;
        Ok(OffscreenContext(GlContext::new()?))
    }
}

/// An off-screen renderer for one model at a fixed resolution (the model's
/// off-screen size when the renderer was made). Not `Send`: its GL context
/// belongs to the thread that made it.
pub struct Renderer<'m> {
    model: &'m Model,
    scene: Box<ffi::mjvScene>,
    context: Box<ffi::mjrContext>,
    option: ffi::mjvOption,
    camera: ffi::mjvCamera,
    perturb: ffi::mjvPerturb,
    width: u32,
    height: u32,
    // Declared last so it is dropped after MuJoCo's GL objects are freed;
    // None only once `into_context` has taken it.
    gl: Option<GlContext>,
}

const MAX_GEOMS: i32 = 10_000;

fn default_with<T>(init: unsafe extern "C" fn(*mut T)) -> Box<T> {
    let mut value = Box::<T>::new_uninit();
    // SAFETY: MuJoCo's mjv_default* / mjr_default* functions initialise every field.
    unsafe {
        init(value.as_mut_ptr());
        value.assume_init()
    }
}

impl<'m> Renderer<'m> {
    /// Makes a GL context and uploads the model's meshes and textures.
    pub fn new(model: &'m Model) -> Result<Renderer<'m>> {
        Self::in_context(model, OffscreenContext::new()?)
    }

    /// [`Renderer::new`] in a context another renderer handed back.
    pub fn in_context(model: &'m Model, context: OffscreenContext) -> Result<Renderer<'m>> {
        let (width, height) = model.offscreen_size();
        if width == 0 || height == 0 {
            return Err(Error::Usage("the model's off-screen size is zero".into()));
        }
        let OffscreenContext(mut gl) = context;
        gl.make_current()?;
        let mut scene = default_with(ffi::mjv_defaultScene);
        let mut context = default_with(ffi::mjr_defaultContext);
        // SAFETY: a GL context is current; scene and context were default-initialised.
        unsafe {
            ffi::mjv_makeScene(model.as_ptr(), &mut *scene, MAX_GEOMS);
            ffi::mjr_makeContext(
                model.as_ptr(),
                &mut *context,
                ffi::mjtFontScale::mjFONTSCALE_100 as i32,
            );
            ffi::mjr_setBuffer(ffi::mjtFramebuffer::mjFB_OFFSCREEN as i32, &mut *context);
        }
        let renderer = Renderer {
            model,
            scene,
            option: *default_with(ffi::mjv_defaultOption),
            camera: *default_with(ffi::mjv_defaultCamera),
            perturb: *default_with(ffi::mjv_defaultPerturb),
            context,
            width,
            height,
            gl: Some(gl),
        };
        if renderer.context.offWidth < width as i32 || renderer.context.offHeight < height as i32 {
            return Err(Error::Gl(format!(
                "MuJoCo made a {}x{} off-screen buffer, {width}x{height} was asked for",
                renderer.context.offWidth, renderer.context.offHeight
            )));
        }
        Ok(renderer)
    }

    pub fn size(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// Frees the model's GL objects and hands back the context, for the
    /// next model's renderer on this thread; None if it could not be made
    /// current to free them (then it is destroyed, and they with it).
    pub fn into_context(mut self) -> Option<OffscreenContext> {
        let mut gl = self.gl.take()?;
        gl.make_current().ok()?;
        // SAFETY: the context is current; the mjrContext was made in it and
        // is freed once (Drop skips it once `gl` is taken).
        unsafe { ffi::mjr_freeContext(&mut *self.context) };
        Some(OffscreenContext(gl))
    }

    fn make_current(&mut self) -> Result<()> {
        match self.gl.as_mut() {
            Some(gl) => gl.make_current(),
            None => Err(Error::Gl("the renderer's context was handed on".into())),
        }
    }

    /// Renders model camera `camera` in the state `data`.
    pub fn render(
        &mut self,
        data: &mut Data<'_>,
        camera: usize,
        options: &RenderOptions,
    ) -> Result<RenderedImages> {
        self.check(data, camera, options)?;
        self.make_current()?;
        self.camera.type_ = ffi::mjtCamera::mjCAMERA_FIXED as i32;
        self.camera.fixedcamid = camera as i32;
        for (group, visible) in self.option.geomgroup.iter_mut().enumerate() {
            *visible = u8::from(!options.hidden_groups.contains(&group));
        }
        // SAFETY: the GL context is current; model, data and scene belong together.
        unsafe {
            ffi::mjv_updateScene(
                self.model.as_ptr(),
                data.as_mut_ptr(),
                &self.option,
                &self.perturb,
                &mut self.camera,
                ffi::mjtCatBit::mjCAT_ALL as i32,
                &mut *self.scene,
            );
        }
        let w = self.width as usize;
        let (mut rgb, zbuffer) = self.draw(options, false, true);
        let (near, far) = self.model.clip_range();
        let mut depth: Vec<f32> = zbuffer
            .iter()
            .map(|&z| linearize_depth(z, near, far))
            .collect();
        let mut segmentation = Vec::new();
        if options.segmentation {
            let (ids, _) = self.draw(options, true, false);
            segmentation = self.body_ids(&ids);
            flip_rows(&mut segmentation, w);
        }
        flip_rows(&mut rgb, 3 * w);
        flip_rows(&mut depth, w);
        Ok(RenderedImages {
            width: self.width,
            height: self.height,
            rgb,
            depth,
            segmentation,
        })
    }

    /// Refuses a state of another model, a camera or geom group that does
    /// not exist, and shadows from a model without a shadow map.
    fn check(&self, data: &Data<'_>, camera: usize, options: &RenderOptions) -> Result<()> {
        if !std::ptr::eq(data.model(), self.model) {
            return Err(Error::Usage(
                "render: the data belongs to another model than the renderer".into(),
            ));
        }
        if camera >= self.model.ncam() {
            return Err(Error::Usage(format!(
                "render: camera id {camera} out of range (model has {})",
                self.model.ncam()
            )));
        }
        if options.shadows && self.model.shadow_map_size() == 0 {
            return Err(Error::Usage(
                "render: shadows asked of a model with no shadow map (visual/quality shadowsize 0)"
                    .into(),
            ));
        }
        if let Some(g) = options.hidden_groups.iter().find(|&&g| g >= 6) {
            return Err(Error::Usage(format!(
                "render: geom group {g} does not exist (0..6)"
            )));
        }
        Ok(())
    }

    /// Draws the updated scene once (colour, or segmentation ids when
    /// `segment`) and reads back RGB and, when `with_depth`, the z-buffer,
    /// rows bottom to top. Requires the GL context current and the scene
    /// updated (`render` does both).
    fn draw(
        &mut self,
        options: &RenderOptions,
        segment: bool,
        with_depth: bool,
    ) -> (Vec<u8>, Vec<f32>) {
        let (w, h) = (self.width as usize, self.height as usize);
        let viewport = ffi::mjrRect {
            left: 0,
            bottom: 0,
            width: w as i32,
            height: h as i32,
        };
        let mut rgb = vec![0u8; 3 * w * h];
        let mut zbuffer = vec![0f32; if with_depth { w * h } else { 0 }];
        let z_ptr = if with_depth {
            zbuffer.as_mut_ptr()
        } else {
            std::ptr::null_mut()
        };
        self.set_flags(options, segment);
        // SAFETY: the GL context is current and the scene updated (see above);
        // the buffers hold w*h pixels (or the depth pointer is null).
        unsafe {
            ffi::mjr_render(viewport, &mut *self.scene, &*self.context);
            ffi::mjr_readPixels(rgb.as_mut_ptr(), z_ptr, viewport, &*self.context);
        }
        self.set_flags(options, false);
        (rgb, zbuffer)
    }

    /// Body id at each pixel of a segmentation pass (ids are RGB-encoded
    /// scene geom indices + 1; 0 where nothing was drawn).
    fn body_ids(&self, ids: &[u8]) -> Vec<u32> {
        let bodies = self.segment_bodies();
        ids.chunks_exact(3)
            .map(|p| {
                let segid = p[0] as usize | (p[1] as usize) << 8 | (p[2] as usize) << 16;
                segid
                    .checked_sub(1)
                    .and_then(|s| bodies.get(s).copied())
                    .unwrap_or(0)
            })
            .collect()
    }

    fn set_flags(&mut self, options: &RenderOptions, segment: bool) {
        use ffi::mjtRndFlag::*;
        let flags = &mut self.scene.flags;
        flags[mjRND_SHADOW as usize] = u8::from(options.shadows && !segment);
        flags[mjRND_REFLECTION as usize] = u8::from(options.reflections && !segment);
        flags[mjRND_SKYBOX as usize] = u8::from(options.skybox && !segment);
        flags[mjRND_FOG as usize] = 0;
        flags[mjRND_HAZE as usize] = 0;
        flags[mjRND_SEGMENT as usize] = u8::from(segment);
        flags[mjRND_IDCOLOR as usize] = u8::from(segment);
    }

    /// Body id of each scene geom, indexed by segmentation id.
    fn segment_bodies(&self) -> Vec<u32> {
        let n = self.scene.ngeom.max(0) as usize;
        // SAFETY: the scene holds ngeom initialised geoms after mjv_updateScene.
        let geoms = unsafe { std::slice::from_raw_parts(self.scene.geoms, n) };
        let mut bodies = vec![0u32; n];
        for g in geoms {
            let is_geom = g.objtype == ffi::mjtObj::mjOBJ_GEOM as i32;
            if let (true, Ok(seg)) = (is_geom, usize::try_from(g.segid))
                && seg < n
                && (g.objid as usize) < self.model.ngeom()
            {
                bodies[seg] = self.model.geom_body(g.objid as usize) as u32;
            }
        }
        bodies
    }
}

impl Drop for Renderer<'_> {
    fn drop(&mut self) {
        // Free MuJoCo's GL objects while their context is current; if it cannot
        // be made current, the context's own destruction releases them (and
        // after `into_context` they are freed already).
        if self.make_current().is_ok() {
            // SAFETY: context and scene were made in `new` and are freed once.
            unsafe { ffi::mjr_freeContext(&mut *self.context) };
        }
        // SAFETY: the scene was made in `new`; freeing needs no GL.
        unsafe { ffi::mjv_freeScene(&mut *self.scene) };
    }
}

/// Depth (m) from an OpenGL [0, 1] z-buffer value of a perspective projection
/// with clip planes `near` and `far`; NaN for the far plane (nothing hit).
pub(crate) fn linearize_depth(z: f32, near: f64, far: f64) -> f32 {
    if z >= 1.0 {
        return f32::NAN;
    }
    (near / (1.0 - z as f64 * (1.0 - near / far))) as f32
}

fn flip_rows<T>(pixels: &mut [T], row_len: usize) {
    let rows = pixels.len() / row_len;
    for r in 0..rows / 2 {
        let (top, bottom) = pixels.split_at_mut((rows - 1 - r) * row_len);
        top[r * row_len..(r + 1) * row_len].swap_with_slice(&mut bottom[..row_len]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linearize_inverts_the_perspective_z_buffer() {
        let (near, far) = (0.05, 50.0);
        for &d in &[0.1, 0.5, 1.0, 2.5, 10.0] {
            // OpenGL: z_ndc = (f+n)/(f-n) - 2fn/((f-n) d), window z = (z_ndc + 1) / 2.
            let z_ndc = (far + near) / (far - near) - 2.0 * far * near / ((far - near) * d);
            let z = ((z_ndc + 1.0) / 2.0) as f32;
            assert!(
                (linearize_depth(z, near, far) as f64 - d).abs() < 1e-4 * d * d,
                "{d}"
            );
        }
        assert!(linearize_depth(1.0, near, far).is_nan());
    }

    #[test]
    fn flip_rows_reverses_row_order() {
        let mut v = vec![1, 2, 3, 4, 5, 6];
        flip_rows(&mut v, 2);
        assert_eq!(v, vec![5, 6, 3, 4, 1, 2]);
    }
}
