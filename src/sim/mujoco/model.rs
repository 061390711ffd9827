//! `Model`: an owned, compiled `mjModel`.

use super::ffi;
use crate::error::{Error, Result};
use std::ffi::{CStr, CString, c_char, c_int};
use std::path::Path;
use std::ptr::NonNull;

/// Kinds of named MuJoCo objects that edgegrasp looks up.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ObjectKind {
    Body,
    Geom,
    Camera,
    Joint,
    Actuator,
}

impl ObjectKind {
    fn raw(self) -> c_int {
        (match self {
            ObjectKind::Body => ffi::mjtObj::mjOBJ_BODY,
            ObjectKind::Geom => ffi::mjtObj::mjOBJ_GEOM,
            ObjectKind::Camera => ffi::mjtObj::mjOBJ_CAMERA,
            ObjectKind::Joint => ffi::mjtObj::mjOBJ_JOINT,
            ObjectKind::Actuator => ffi::mjtObj::mjOBJ_ACTUATOR,
        }) as c_int
    }
}

/// A compiled MuJoCo model (`mjModel`), read-only once simulation starts.
pub struct Model {
    raw: NonNull<ffi::mjModel>,
}

// SAFETY: an mjModel is plain memory that MuJoCo only reads during simulation
// and rendering; sharing it across threads is what MuJoCo documents for
// multi-threaded rollouts. Mutation needs `&mut Model`.
unsafe impl Send for Model {}
unsafe impl Sync for Model {}

const ERROR_LEN: usize = 1000;

impl Model {
    /// Loads and compiles an MJCF file.
    pub fn from_file(path: &Path) -> Result<Model> {
        super::init()?;
        let meta = std::fs::metadata(path)
            .map_err(|e| Error::input(path, format!("cannot read MJCF: {e}")))?;
        if !meta.is_file() {
            return Err(Error::input(path, "not a file"));
        }
        let c_path = CString::new(path.as_os_str().as_encoded_bytes())
            .map_err(|_| Error::input(path, "path contains a NUL byte"))?;
        load(&c_path, std::ptr::null()).map_err(|msg| Error::input(path, msg))
    }

    /// Compiles MJCF text held in memory (through MuJoCo's virtual file system,
    /// since 2.2 has no `mj_loadXMLString`). Assets the text names by file must
    /// be given with absolute paths.
    pub fn from_xml_str(xml: &str) -> Result<Model> {
        super::init()?;
        let vfs = Vfs::with_file("model.xml", xml.as_bytes()).map_err(Error::MuJoCo)?;
        let name = CString::new("model.xml").expect("literal has no NUL");
        load(&name, vfs.as_ptr()).map_err(Error::MuJoCo)
    }

    pub(crate) fn as_ptr(&self) -> *const ffi::mjModel {
        self.raw.as_ptr()
    }

    fn raw(&self) -> &ffi::mjModel {
        // SAFETY: `raw` is a valid model for the life of `self`.
        unsafe { self.raw.as_ref() }
    }

    /// Number of generalised coordinates.
    pub fn nq(&self) -> usize {
        self.raw().nq as usize
    }
    /// Number of degrees of freedom.
    pub fn nv(&self) -> usize {
        self.raw().nv as usize
    }
    /// Number of actuators.
    pub fn nu(&self) -> usize {
        self.raw().nu as usize
    }
    /// Number of bodies, the world body 0 included.
    pub fn nbody(&self) -> usize {
        self.raw().nbody as usize
    }
    /// Number of geoms.
    pub fn ngeom(&self) -> usize {
        self.raw().ngeom as usize
    }
    /// Number of cameras.
    pub fn ncam(&self) -> usize {
        self.raw().ncam as usize
    }
    /// Simulation time step (s).
    pub fn timestep(&self) -> f64 {
        self.raw().opt.timestep
    }
    /// Gravity vector (m/s^2).
    pub fn gravity(&self) -> [f64; 3] {
        self.raw().opt.gravity
    }

    /// The id of a named object, if the model has one.
    pub fn id(&self, kind: ObjectKind, name: &str) -> Option<usize> {
        let c_name = CString::new(name).ok()?;
        // SAFETY: valid model and NUL-terminated name.
        let id = unsafe { ffi::mj_name2id(self.as_ptr(), kind.raw(), c_name.as_ptr()) };
        (id >= 0).then_some(id as usize)
    }

    /// The name of an object, if it has one.
    pub fn name(&self, kind: ObjectKind, id: usize) -> Option<String> {
        // SAFETY: valid model; MuJoCo checks the id range and returns NULL outside it.
        let ptr = unsafe { ffi::mj_id2name(self.as_ptr(), kind.raw(), id as c_int) };
        // SAFETY: a non-NULL result points into the model's NUL-terminated name buffer.
        (!ptr.is_null()).then(|| {
            unsafe { CStr::from_ptr(ptr) }
                .to_string_lossy()
                .into_owned()
        })
    }

    /// The body a geom belongs to.
    pub fn geom_body(&self, geom: usize) -> usize {
        assert!(geom < self.ngeom(), "geom id {geom} out of range");
        // SAFETY: geom_bodyid has ngeom entries.
        unsafe { *self.raw().geom_bodyid.add(geom) as usize }
    }

    /// The mocap index of a body, when it is a mocap body.
    pub fn body_mocap(&self, body: usize) -> Option<usize> {
        assert!(body < self.nbody(), "body id {body} out of range");
        // SAFETY: body_mocapid has nbody entries.
        let id = unsafe { *self.raw().body_mocapid.add(body) };
        (id >= 0).then_some(id as usize)
    }

    /// Number of mocap bodies.
    pub fn nmocap(&self) -> usize {
        self.raw().nmocap as usize
    }

    /// Where a joint's coordinates start in qpos.
    pub fn joint_qpos_address(&self, joint: usize) -> usize {
        assert!(
            joint < self.raw().njnt as usize,
            "joint id {joint} out of range"
        );
        // SAFETY: jnt_qposadr has njnt entries.
        unsafe { *self.raw().jnt_qposadr.add(joint) as usize }
    }

    /// Where a joint's velocities start in qvel.
    pub fn joint_dof_address(&self, joint: usize) -> usize {
        assert!(
            joint < self.raw().njnt as usize,
            "joint id {joint} out of range"
        );
        // SAFETY: jnt_dofadr has njnt entries.
        unsafe { *self.raw().jnt_dofadr.add(joint) as usize }
    }

    /// Vertical field of view of a camera (degrees).
    pub fn camera_fovy(&self, camera: usize) -> f64 {
        assert!(camera < self.ncam(), "camera id {camera} out of range");
        // SAFETY: cam_fovy has ncam entries.
        unsafe { *self.raw().cam_fovy.add(camera) }
    }

    /// Near and far clipping distances of every camera (m): `visual/map`
    /// znear and zfar scaled by the model's extent, as MuJoCo's renderer uses them.
    pub fn clip_range(&self) -> (f64, f64) {
        let m = self.raw();
        let extent = m.stat.extent;
        (
            m.vis.map.znear as f64 * extent,
            m.vis.map.zfar as f64 * extent,
        )
    }

    /// Off-screen buffer size (`visual/global offwidth offheight`), the default render resolution.
    pub fn offscreen_size(&self) -> (u32, u32) {
        let g = &self.raw().vis.global;
        (g.offwidth.max(0) as u32, g.offheight.max(0) as u32)
    }

    /// Side of the shadow map (`visual/quality shadowsize`); 0: the model has none.
    pub fn shadow_map_size(&self) -> u32 {
        self.raw().vis.quality.shadowsize.max(0) as u32
    }

    /// Sets the simulation time step (s) of `Data` stepped afterwards.
    pub fn set_timestep(&mut self, timestep: f64) -> Result<()> {
        self.set_positive_option(
            timestep,
            |o| &mut o.timestep,
            || format!("time step {timestep} s"),
        )
    }

    /// The ratio of frictional to normal constraint impedance (elliptic cones).
    pub fn impratio(&self) -> f64 {
        self.raw().opt.impratio
    }

    /// Sets the impedance ratio of `Data` stepped afterwards: above 1 the
    /// friction is stiffer than the normal force's constraint.
    pub fn set_impratio(&mut self, impratio: f64) -> Result<()> {
        self.set_positive_option(
            impratio,
            |o| &mut o.impratio,
            || format!("impratio {impratio}"),
        )
    }

    /// Sets one positive `mjOption` number; `what` names the value in the error.
    fn set_positive_option(
        &mut self,
        value: f64,
        field: fn(&mut ffi::mjOption) -> &mut f64,
        what: impl FnOnce() -> String,
    ) -> Result<()> {
        if !(value.is_finite() && value > 0.0) {
            return Err(Error::Usage(format!(
                "{} must be a positive number",
                what()
            )));
        }
        // SAFETY: `&mut self` proves no `Data` borrows the model; a plain double.
        *field(unsafe { &mut self.raw.as_mut().opt }) = value;
        Ok(())
    }

    /// Sets the off-screen buffer size used by renderers created afterwards.
    pub fn set_offscreen_size(&mut self, width: u32, height: u32) -> Result<()> {
        const MAX: u32 = 16384;
        if width == 0 || height == 0 || width > MAX || height > MAX {
            return Err(Error::Usage(format!(
                "render size {width}x{height} must be within 1..={MAX} pixels a side"
            )));
        }
        // SAFETY: `&mut self` proves nothing borrows the model; these are plain ints.
        let g = unsafe { &mut self.raw.as_mut().vis.global };
        g.offwidth = width as c_int;
        g.offheight = height as c_int;
        Ok(())
    }
}

impl Drop for Model {
    fn drop(&mut self) {
        // SAFETY: we own the model and nothing borrows it any more.
        unsafe { ffi::mj_deleteModel(self.raw.as_ptr()) }
    }
}

fn load(name: &CStr, vfs: *const ffi::mjVFS) -> Result<Model, String> {
    let mut error = [0 as c_char; ERROR_LEN];
    // SAFETY: name is NUL-terminated, vfs is NULL or a valid VFS, error has ERROR_LEN bytes.
    let raw =
        unsafe { ffi::mj_loadXML(name.as_ptr(), vfs, error.as_mut_ptr(), ERROR_LEN as c_int) };
    match NonNull::new(raw) {
        Some(mut raw) => {
            // No multisampling: a multisampled depth buffer is read back from
            // one sample, a fraction of a pixel off the pixel centre (measured
            // (-0.125, +0.375) px with 4 samples), and segmentation ids would
            // blend at object borders. A depth sensor samples pixel centres.
            // SAFETY: the model was just created and nothing else refers to it.
            unsafe { raw.as_mut().vis.quality.offsamples = 0 };
            Ok(Model { raw })
        }
        None => {
            // SAFETY: MuJoCo NUL-terminates the message within ERROR_LEN.
            let msg = unsafe { CStr::from_ptr(error.as_ptr()) }
                .to_string_lossy()
                .trim()
                .to_string();
            Err(if msg.is_empty() {
                "MuJoCo could not load the model".to_string()
            } else {
                msg.replace('\n', " ")
            })
        }
    }
}

/// MuJoCo's virtual file system. The struct is about 2 MB, so it lives on the heap.
struct Vfs {
    raw: Box<std::mem::MaybeUninit<ffi::mjVFS>>,
}

impl Vfs {
    fn with_file(name: &str, contents: &[u8]) -> Result<Vfs, String> {
        let mut raw = Box::<ffi::mjVFS>::new_uninit();
        // SAFETY: mj_defaultVFS initialises every field it reads later (nfile = 0).
        unsafe { ffi::mj_defaultVFS(raw.as_mut_ptr()) };
        let vfs = Vfs { raw };
        let c_name = CString::new(name).map_err(|_| "VFS file name contains NUL".to_string())?;
        let size =
            c_int::try_from(contents.len()).map_err(|_| "MJCF text too large".to_string())?;
        let vfs_ptr = vfs.raw.as_ptr() as *mut ffi::mjVFS;
        // SAFETY: valid VFS; MuJoCo allocates `size` bytes for the new file.
        let status = unsafe { ffi::mj_makeEmptyFileVFS(vfs_ptr, c_name.as_ptr(), size) };
        if status != 0 {
            return Err(format!("MuJoCo VFS refused {name} (status {status})"));
        }
        // SAFETY: the file just made is the last one; its buffer holds `size` bytes.
        unsafe {
            let v = &mut *vfs_ptr;
            let index = (v.nfile - 1) as usize;
            std::ptr::copy_nonoverlapping(
                contents.as_ptr(),
                v.filedata[index] as *mut u8,
                contents.len(),
            );
        }
        Ok(vfs)
    }

    fn as_ptr(&self) -> *const ffi::mjVFS {
        self.raw.as_ptr()
    }
}

impl Drop for Vfs {
    fn drop(&mut self) {
        // SAFETY: the VFS was initialised in `with_file`; this frees its file buffers.
        unsafe { ffi::mj_deleteVFS(self.raw.as_mut_ptr()) }
    }
}
