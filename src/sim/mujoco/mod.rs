//! The MuJoCo 2.2.2 binding layer: the only place in edgegrasp with `unsafe`.
//!
//! `ffi` holds bindgen's declarations, pinned to 2.2.2 by their layout
//! assertions. Everything MuJoCo allocates is owned by one wrapper with a
//! `Drop` ([`Model`], [`Data`], [`Renderer`]), so safe code cannot leak or
//! double-free it. The invariants the wrappers keep:
//!
//! * a `Model` is never mutated once a `Data` or `Renderer` borrows it, so the
//!   sizes MuJoCo derived from it (nq, nbody, ...) stay valid for every slice
//!   handed out;
//! * a `Data` is only ever used with the `Model` it was made from (it borrows it);
//! * MuJoCo's error callback never returns into MuJoCo (it reports and exits),
//!   and its warning callback only records text: no Rust panic unwinds
//!   through C frames.

mod data;
#[rustfmt::skip]
mod ffi;
mod gl;
mod model;
mod render;

pub use data::{Contact, Data, Warning};
pub use gl::{GlBackend, gl_backend};
pub use model::{Model, ObjectKind};
pub use render::{OffscreenContext, RenderOptions, RenderedImages, Renderer};

use crate::error::{Error, Result};
use std::cell::RefCell;
use std::ffi::{CStr, c_char};
use std::sync::OnceLock;

/// The one MuJoCo release these bindings match.
pub const MUJOCO_VERSION: i32 = 222;

thread_local! {
    /// The last warning MuJoCo printed on this thread.
    static LAST_WARNING: RefCell<Option<String>> = const { RefCell::new(None) };
}

unsafe extern "C" fn on_error(msg: *const c_char) {
    // SAFETY: MuJoCo passes a NUL-terminated message.
    let text = unsafe { CStr::from_ptr(msg) }.to_string_lossy();
    // MuJoCo's code after mju_error assumes it does not return, so neither do we.
    eprintln!("edgegrasp: MuJoCo fatal error: {text}");
    std::process::exit(3);
}

unsafe extern "C" fn on_warning(msg: *const c_char) {
    // SAFETY: MuJoCo passes a NUL-terminated message.
    let text = unsafe { CStr::from_ptr(msg) }
        .to_string_lossy()
        .into_owned();
    LAST_WARNING.with(|w| *w.borrow_mut() = Some(text));
}

/// Takes the last warning text MuJoCo reported on this thread, if any.
pub(crate) fn take_last_warning() -> Option<String> {
    LAST_WARNING.with(|w| w.borrow_mut().take())
}

/// Checks the linked library is MuJoCo 2.2.2 and installs the error and warning
/// callbacks. Every constructor calls it; it runs once per process.
pub fn init() -> Result<()> {
    static INIT: OnceLock<Result<(), String>> = OnceLock::new();
    INIT.get_or_init(|| {
        // SAFETY: mj_version has no preconditions.
        let version = unsafe { ffi::mj_version() };
        if version != MUJOCO_VERSION {
            return Err(format!(
                "edgegrasp is built for MuJoCo 2.2.2 (version {MUJOCO_VERSION}), \
                 but the loaded libmujoco reports {version}; install Debian's libmujoco-dev 2.2.2"
            ));
        }
        // SAFETY: writing the callback globals before any other MuJoCo call of
        // this process; both callbacks are `extern "C"` and never unwind.
        unsafe {
            ffi::mju_user_error = Some(on_error);
            ffi::mju_user_warning = Some(on_warning);
        }
        Ok(())
    })
    .clone()
    .map_err(Error::MuJoCo)
}

/// MuJoCo's version string, e.g. "2.2.2".
pub fn version_string() -> String {
    // SAFETY: returns a pointer to a static NUL-terminated string.
    unsafe { CStr::from_ptr(ffi::mj_versionString()) }
        .to_string_lossy()
        .into_owned()
}
