//! `Data`: the mutable simulation state (`mjData`) of one `Model`.

use super::{Model, ffi};
use crate::error::{Error, Result};
use std::ptr::NonNull;

/// A warning MuJoCo raised during a step: the state is not to be trusted.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("MuJoCo warning {kind} at t = {time:.4} s: {message}")]
pub struct Warning {
    /// MuJoCo's warning kind, e.g. `BADQACC` (the solver diverged).
    pub kind: &'static str,
    /// Simulated time of the step that raised it (s).
    pub time: f64,
    /// MuJoCo's own text for it.
    pub message: String,
}

const WARNING_NAMES: [&str; ffi::mjtWarning::mjNWARNING as usize] = [
    "INERTIA",
    "CONTACTFULL",
    "CNSTRFULL",
    "VGEOMFULL",
    "BADQPOS",
    "BADQVEL",
    "BADQACC",
    "BADCTRL",
];

/// One active contact after a step or `forward`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    pub geom1: usize,
    pub geom2: usize,
    /// Contact point in world coordinates (m).
    pub pos: [f64; 3],
    /// Contact normal in world coordinates, pointing from geom1 to geom2.
    pub normal: [f64; 3],
    /// Signed distance (m); negative means penetration.
    pub dist: f64,
    /// Normal force (N), >= 0.
    pub normal_force: f64,
    /// Magnitude of the tangential (friction) force (N).
    pub friction_force: f64,
}

/// Simulation state of one model. Borrowing the model guarantees it outlives
/// the data and that they were made for each other.
pub struct Data<'m> {
    raw: NonNull<ffi::mjData>,
    model: &'m Model,
}

// SAFETY: an mjData is owned memory touched only through `&mut self` (or read
// through `&self`); moving it to another thread is sound. The model is Sync.
unsafe impl Send for Data<'_> {}

impl<'m> Data<'m> {
    /// Fresh state at the model's reference configuration, with `mj_forward` applied.
    pub fn new(model: &'m Model) -> Result<Data<'m>> {
        // SAFETY: valid model.
        let raw = unsafe { ffi::mj_makeData(model.as_ptr()) };
        let raw = NonNull::new(raw)
            .ok_or_else(|| Error::MuJoCo("mj_makeData failed (out of memory?)".into()))?;
        let mut data = Data { raw, model };
        data.forward();
        Ok(data)
    }

    pub fn model(&self) -> &'m Model {
        self.model
    }

    pub(crate) fn as_ptr(&self) -> *const ffi::mjData {
        self.raw.as_ptr()
    }

    pub(crate) fn as_mut_ptr(&mut self) -> *mut ffi::mjData {
        self.raw.as_ptr()
    }

    fn raw(&self) -> &ffi::mjData {
        // SAFETY: valid for the life of self.
        unsafe { self.raw.as_ref() }
    }

    /// Back to the model's reference configuration (`mj_resetData` + `mj_forward`).
    pub fn reset(&mut self) {
        // SAFETY: data made for this model.
        unsafe { ffi::mj_resetData(self.model.as_ptr(), self.raw.as_ptr()) };
        self.forward();
    }

    /// Recomputes positions, contacts and forces for the current state without stepping.
    pub fn forward(&mut self) {
        // SAFETY: data made for this model.
        unsafe { ffi::mj_forward(self.model.as_ptr(), self.raw.as_ptr()) }
    }

    /// One time step. A warning raised during it (divergence, contact buffer
    /// full, ...) is returned as an error so the caller can record the trial as
    /// unstable rather than trust it.
    pub fn step(&mut self) -> Result<(), Warning> {
        let before = self.raw().warning.map(|w| w.number);
        // SAFETY: data made for this model.
        unsafe { ffi::mj_step(self.model.as_ptr(), self.raw.as_ptr()) };
        let after = self.raw().warning.map(|w| w.number);
        let message = super::take_last_warning();
        match (0..after.len()).find(|&i| after[i] > before[i]) {
            None => Ok(()),
            Some(i) => Err(Warning {
                kind: WARNING_NAMES[i],
                time: self.time(),
                message: message
                    .unwrap_or_else(|| format!("info {}", self.raw().warning[i].lastinfo)),
            }),
        }
    }

    /// Steps until `duration` seconds of simulated time have passed.
    pub fn step_for(&mut self, duration: f64) -> Result<(), Warning> {
        let steps = (duration / self.model.timestep()).round() as usize;
        (0..steps).try_for_each(|_| self.step())
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.raw().time
    }

    fn slice(&self, ptr: *mut f64, len: usize) -> &[f64] {
        // SAFETY: every array passed in is sized by the model this data was made for.
        unsafe { std::slice::from_raw_parts(ptr, len) }
    }

    fn slice_mut(&mut self, ptr: *mut f64, len: usize) -> &mut [f64] {
        // SAFETY: as `slice`, and &mut self gives exclusive access.
        unsafe { std::slice::from_raw_parts_mut(ptr, len) }
    }

    /// Generalised positions (nq).
    pub fn qpos(&self) -> &[f64] {
        self.slice(self.raw().qpos, self.model.nq())
    }
    pub fn qpos_mut(&mut self) -> &mut [f64] {
        let (ptr, n) = (self.raw().qpos, self.model.nq());
        self.slice_mut(ptr, n)
    }
    /// Generalised velocities (nv).
    pub fn qvel(&self) -> &[f64] {
        self.slice(self.raw().qvel, self.model.nv())
    }
    pub fn qvel_mut(&mut self) -> &mut [f64] {
        let (ptr, n) = (self.raw().qvel, self.model.nv());
        self.slice_mut(ptr, n)
    }
    /// Actuator controls (nu).
    pub fn ctrl(&self) -> &[f64] {
        self.slice(self.raw().ctrl, self.model.nu())
    }
    pub fn ctrl_mut(&mut self) -> &mut [f64] {
        let (ptr, n) = (self.raw().ctrl, self.model.nu());
        self.slice_mut(ptr, n)
    }

    /// Moves mocap body `mocap` (index among the mocap bodies) to a world position.
    pub fn set_mocap_pos(&mut self, mocap: usize, pos: [f64; 3]) {
        let n = self.model.nmocap();
        assert!(mocap < n, "mocap id {mocap} out of range 0..{n}");
        let ptr = self.raw().mocap_pos;
        self.slice_mut(ptr, 3 * n)[3 * mocap..3 * mocap + 3].copy_from_slice(&pos);
    }

    /// Orients mocap body `mocap` by a quaternion (w, x, y, z).
    pub fn set_mocap_quat(&mut self, mocap: usize, quat: [f64; 4]) {
        let n = self.model.nmocap();
        assert!(mocap < n, "mocap id {mocap} out of range 0..{n}");
        let ptr = self.raw().mocap_quat;
        self.slice_mut(ptr, 4 * n)[4 * mocap..4 * mocap + 4].copy_from_slice(&quat);
    }

    fn vec3(&self, ptr: *mut f64, count: usize, id: usize) -> [f64; 3] {
        assert!(id < count, "id {id} out of range 0..{count}");
        let s = self.slice(ptr, 3 * count);
        [s[3 * id], s[3 * id + 1], s[3 * id + 2]]
    }

    fn mat3(&self, ptr: *mut f64, count: usize, id: usize) -> [f64; 9] {
        assert!(id < count, "id {id} out of range 0..{count}");
        let s = self.slice(ptr, 9 * count);
        s[9 * id..9 * id + 9].try_into().expect("9 entries")
    }

    /// World position of a body's frame (m).
    pub fn body_pos(&self, body: usize) -> [f64; 3] {
        self.vec3(self.raw().xpos, self.model.nbody(), body)
    }
    /// World orientation of a body's frame as a quaternion (w, x, y, z).
    pub fn body_quat(&self, body: usize) -> [f64; 4] {
        let n = self.model.nbody();
        assert!(body < n, "body id {body} out of range 0..{n}");
        let s = self.slice(self.raw().xquat, 4 * n);
        [
            s[4 * body],
            s[4 * body + 1],
            s[4 * body + 2],
            s[4 * body + 3],
        ]
    }
    /// World position of a geom (m).
    pub fn geom_pos(&self, geom: usize) -> [f64; 3] {
        self.vec3(self.raw().geom_xpos, self.model.ngeom(), geom)
    }
    /// World orientation of a geom, row-major 3x3.
    pub fn geom_rot(&self, geom: usize) -> [f64; 9] {
        self.mat3(self.raw().geom_xmat, self.model.ngeom(), geom)
    }
    /// World position of a camera (m).
    pub fn camera_pos(&self, camera: usize) -> [f64; 3] {
        self.vec3(self.raw().cam_xpos, self.model.ncam(), camera)
    }
    /// World orientation of a camera, row-major 3x3; its columns are the
    /// camera's x (right), y (up) and z (backward, MuJoCo looks along -z) axes.
    pub fn camera_rot(&self, camera: usize) -> [f64; 9] {
        self.mat3(self.raw().cam_xmat, self.model.ncam(), camera)
    }

    /// The active contacts with their forces.
    pub fn contacts(&self) -> impl ExactSizeIterator<Item = Contact> + '_ {
        let d = self.raw();
        let n = d.ncon.max(0) as usize;
        // SAFETY: d.contact holds ncon valid entries after a step or forward.
        let contacts = unsafe { std::slice::from_raw_parts(d.contact, n) };
        contacts.iter().enumerate().map(move |(i, c)| {
            let mut force = [0.0f64; 6];
            // SAFETY: i < ncon; result has room for 6 numbers.
            unsafe {
                ffi::mj_contactForce(
                    self.model.as_ptr(),
                    self.as_ptr(),
                    i as i32,
                    force.as_mut_ptr(),
                )
            };
            Contact {
                geom1: c.geom1 as usize,
                geom2: c.geom2 as usize,
                pos: c.pos,
                normal: [c.frame[0], c.frame[1], c.frame[2]],
                dist: c.dist,
                normal_force: force[0],
                friction_force: force[1].hypot(force[2]),
            }
        })
    }
}

impl Drop for Data<'_> {
    fn drop(&mut self) {
        // SAFETY: we own the data.
        unsafe { ffi::mj_deleteData(self.raw.as_ptr()) }
    }
}
