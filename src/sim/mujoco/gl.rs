//! Off-screen OpenGL contexts for MuJoCo's renderer: EGL (Mesa surfaceless or
//! device platform, or the NVIDIA driver) or OSMesa, chosen by `MUJOCO_GL`.
//!
//! MuJoCo 2.2 makes no context itself: `mjr_makeContext` needs one current and
//! finds the GL entry points once per process by looking for
//! `eglGetProcAddress`, then `OSMesaGetProcAddress`, among the global symbols,
//! then among the loaded libraries. Hence one backend per process, libEGL
//! loaded locally while it is being tried, and OSMesa loaded globally when it
//! is the fallback, so that a failed EGL attempt cannot shadow it.
//!
//! Kept over `khronos-egl`'s dynamic loader: OSMesa has no crate, so a hand
//! loader is needed anyway, and one loader keeps both halves under the one
//! RTLD_LOCAL / RTLD_GLOBAL discipline MuJoCo's once-per-process lookup needs.

use crate::error::{Error, Result};
use libloading::os::unix::{Library, RTLD_GLOBAL, RTLD_LOCAL, RTLD_NOW};
use std::ffi::{c_char, c_int, c_uint, c_void};
use std::sync::OnceLock;

/// Which off-screen GL implementation this process renders with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GlBackend {
    Egl,
    OsMesa,
}

impl std::fmt::Display for GlBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            GlBackend::Egl => "egl",
            GlBackend::OsMesa => "osmesa",
        })
    }
}

type EGLDisplay = *mut c_void;
type EGLConfig = *mut c_void;
type EGLContext = *mut c_void;
type EGLDeviceEXT = *mut c_void;
type EGLint = i32;
type EGLBoolean = c_uint;

const EGL_NONE: EGLint = 0x3038;
const EGL_SURFACE_TYPE: EGLint = 0x3033;
const EGL_PBUFFER_BIT: EGLint = 0x0001;
const EGL_RENDERABLE_TYPE: EGLint = 0x3040;
const EGL_OPENGL_BIT: EGLint = 0x0008;
const EGL_RED_SIZE: EGLint = 0x3024;
const EGL_GREEN_SIZE: EGLint = 0x3023;
const EGL_BLUE_SIZE: EGLint = 0x3022;
const EGL_ALPHA_SIZE: EGLint = 0x3021;
const EGL_DEPTH_SIZE: EGLint = 0x3025;
const EGL_STENCIL_SIZE: EGLint = 0x3026;
const EGL_OPENGL_API: c_uint = 0x30A2;
const EGL_PLATFORM_DEVICE_EXT: c_uint = 0x313F;
const EGL_PLATFORM_SURFACELESS_MESA: c_uint = 0x31DD;

const OSMESA_RGBA: c_uint = 0x1908;
const GL_UNSIGNED_BYTE: c_uint = 0x1401;

struct EglApi {
    _lib: Library,
    get_display: unsafe extern "C" fn(*mut c_void) -> EGLDisplay,
    initialize: unsafe extern "C" fn(EGLDisplay, *mut EGLint, *mut EGLint) -> EGLBoolean,
    choose_config: unsafe extern "C" fn(
        EGLDisplay,
        *const EGLint,
        *mut EGLConfig,
        EGLint,
        *mut EGLint,
    ) -> EGLBoolean,
    bind_api: unsafe extern "C" fn(c_uint) -> EGLBoolean,
    create_context:
        unsafe extern "C" fn(EGLDisplay, EGLConfig, EGLContext, *const EGLint) -> EGLContext,
    make_current:
        unsafe extern "C" fn(EGLDisplay, *mut c_void, *mut c_void, EGLContext) -> EGLBoolean,
    destroy_context: unsafe extern "C" fn(EGLDisplay, EGLContext) -> EGLBoolean,
    get_error: unsafe extern "C" fn() -> EGLint,
    get_platform_display:
        Option<unsafe extern "C" fn(c_uint, *mut c_void, *const EGLint) -> EGLDisplay>,
    query_devices:
        Option<unsafe extern "C" fn(EGLint, *mut EGLDeviceEXT, *mut EGLint) -> EGLBoolean>,
}

struct OsMesaApi {
    _lib: Library,
    create_context_ext:
        unsafe extern "C" fn(c_uint, c_int, c_int, c_int, *mut c_void) -> *mut c_void,
    make_current: unsafe extern "C" fn(*mut c_void, *mut c_void, c_uint, c_int, c_int) -> u8,
    destroy_context: unsafe extern "C" fn(*mut c_void),
}

enum Api {
    Egl(EglApi),
    OsMesa(OsMesaApi),
}

// SAFETY: the tables hold only function pointers into libraries that stay
// loaded for the life of the process; calling them from any thread is allowed
// by EGL and OSMesa.
unsafe impl Send for Api {}
unsafe impl Sync for Api {}

fn open(names: &[&str], flags: c_int) -> Result<Library, String> {
    let mut errors = Vec::new();
    for &name in names {
        // SAFETY: loading a system GL library runs its initialisers, which have no preconditions.
        match unsafe { Library::open(Some(name), flags) } {
            Ok(lib) => return Ok(lib),
            Err(e) => errors.push(e.to_string()),
        }
    }
    Err(errors.join("; "))
}

/// Looks up a symbol and copies the function pointer out.
///
/// SAFETY: the caller names the symbol's true C signature as `T`.
unsafe fn symbol<T: Copy>(lib: &Library, name: &str) -> Result<T, String> {
    // SAFETY: forwarded to the caller.
    unsafe { lib.get::<T>(name.as_bytes()) }
        .map(|s| *s)
        .map_err(|e| format!("{name}: {e}"))
}

impl EglApi {
    fn load() -> Result<EglApi, String> {
        let lib = open(&["libEGL.so.1", "libEGL.so"], RTLD_NOW | RTLD_LOCAL)?;
        // SAFETY: signatures as in the EGL 1.5 headers.
        unsafe {
            let get_proc: unsafe extern "C" fn(*const c_char) -> *mut c_void =
                symbol(&lib, "eglGetProcAddress")?;
            let ext = |name: &[u8]| get_proc(name.as_ptr() as *const c_char);
            let gpd = ext(b"eglGetPlatformDisplayEXT\0");
            let qd = ext(b"eglQueryDevicesEXT\0");
            Ok(EglApi {
                get_display: symbol(&lib, "eglGetDisplay")?,
                initialize: symbol(&lib, "eglInitialize")?,
                choose_config: symbol(&lib, "eglChooseConfig")?,
                bind_api: symbol(&lib, "eglBindAPI")?,
                create_context: symbol(&lib, "eglCreateContext")?,
                make_current: symbol(&lib, "eglMakeCurrent")?,
                destroy_context: symbol(&lib, "eglDestroyContext")?,
                get_error: symbol(&lib, "eglGetError")?,
                get_platform_display: (!gpd.is_null()).then(|| std::mem::transmute(gpd)),
                query_devices: (!qd.is_null()).then(|| std::mem::transmute(qd)),
                _lib: lib,
            })
        }
    }

    /// Displays to try, best first: each EGL device (NVIDIA, DRM, Mesa's
    /// software device), Mesa's surfaceless platform, the default display.
    fn displays(&self) -> Vec<EGLDisplay> {
        let mut out = Vec::new();
        // SAFETY: EGL calls with valid arguments; `devices` has room for `max` entries.
        unsafe {
            if let (Some(gpd), Some(qd)) = (self.get_platform_display, self.query_devices) {
                let mut devices = [std::ptr::null_mut(); 16];
                let mut n: EGLint = 0;
                if qd(devices.len() as EGLint, devices.as_mut_ptr(), &mut n) != 0 {
                    for &dev in &devices[..n.clamp(0, 16) as usize] {
                        out.push(gpd(EGL_PLATFORM_DEVICE_EXT, dev, std::ptr::null()));
                    }
                }
                out.push(gpd(
                    EGL_PLATFORM_SURFACELESS_MESA,
                    std::ptr::null_mut(),
                    std::ptr::null(),
                ));
            }
            out.push((self.get_display)(std::ptr::null_mut()));
        }
        out.retain(|d| !d.is_null());
        out
    }

    fn create(&self) -> Result<(EGLDisplay, EGLContext), String> {
        const CONFIG: [EGLint; 17] = [
            EGL_SURFACE_TYPE,
            EGL_PBUFFER_BIT,
            EGL_RENDERABLE_TYPE,
            EGL_OPENGL_BIT,
            EGL_RED_SIZE,
            8,
            EGL_GREEN_SIZE,
            8,
            EGL_BLUE_SIZE,
            8,
            EGL_ALPHA_SIZE,
            8,
            EGL_DEPTH_SIZE,
            24,
            EGL_STENCIL_SIZE,
            8,
            EGL_NONE,
        ];
        let mut last = String::from("no EGL display found");
        for display in self.displays() {
            // SAFETY: `display` came from EGL; out-pointers are valid locals.
            unsafe {
                let (mut major, mut minor) = (0, 0);
                if (self.initialize)(display, &mut major, &mut minor) == 0 {
                    last = format!("eglInitialize failed (0x{:x})", (self.get_error)());
                    continue;
                }
                let mut config = std::ptr::null_mut();
                let mut n = 0;
                if (self.choose_config)(display, CONFIG.as_ptr(), &mut config, 1, &mut n) == 0
                    || n < 1
                {
                    last =
                        "no EGL config with a pbuffer, RGBA8, depth 24 and desktop OpenGL".into();
                    continue;
                }
                if (self.bind_api)(EGL_OPENGL_API) == 0 {
                    last = "eglBindAPI(EGL_OPENGL_API) failed".into();
                    continue;
                }
                let context =
                    (self.create_context)(display, config, std::ptr::null_mut(), std::ptr::null());
                if context.is_null() {
                    last = format!("eglCreateContext failed (0x{:x})", (self.get_error)());
                    continue;
                }
                return Ok((display, context));
            }
        }
        Err(last)
    }
}

impl OsMesaApi {
    fn load() -> Result<OsMesaApi, String> {
        let lib = open(
            &["libOSMesa.so.8", "libOSMesa.so.6", "libOSMesa.so"],
            RTLD_NOW | RTLD_GLOBAL,
        )?;
        // SAFETY: signatures as in GL/osmesa.h.
        unsafe {
            Ok(OsMesaApi {
                create_context_ext: symbol(&lib, "OSMesaCreateContextExt")?,
                make_current: symbol(&lib, "OSMesaMakeCurrent")?,
                destroy_context: symbol(&lib, "OSMesaDestroyContext")?,
                _lib: lib,
            })
        }
    }
}

fn api() -> Result<&'static Api> {
    static API: OnceLock<Result<Api, String>> = OnceLock::new();
    let chosen = API.get_or_init(|| {
        let want = std::env::var("MUJOCO_GL")
            .unwrap_or_default()
            .to_ascii_lowercase();
        let egl = || {
            let api = EglApi::load()?;
            // Prove a context can be made before committing the process to EGL.
            let (display, context) = api.create()?;
            // SAFETY: context made just above on this display.
            unsafe { (api.destroy_context)(display, context) };
            Ok::<_, String>(Api::Egl(api))
        };
        let osmesa = || OsMesaApi::load().map(Api::OsMesa);
        match want.as_str() {
            "egl" => egl().map_err(|e| format!("MUJOCO_GL=egl, but EGL failed: {e}")),
            "osmesa" => osmesa().map_err(|e| format!("MUJOCO_GL=osmesa, but OSMesa failed: {e}")),
            "" => egl().or_else(|egl_err| {
                osmesa().map_err(|osm_err| {
                    format!(
                        "neither EGL ({egl_err}) nor OSMesa ({osm_err}) works; \
                         run scripts/install-deps (libegl-mesa0, libosmesa6-dev)"
                    )
                })
            }),
            other => Err(format!(
                "MUJOCO_GL={other} is not supported; use egl or osmesa"
            )),
        }
    });
    chosen.as_ref().map_err(|e| Error::Gl(e.clone()))
}

/// The backend this process renders with, choosing it on first use.
pub fn gl_backend() -> Result<GlBackend> {
    Ok(match api()? {
        Api::Egl(_) => GlBackend::Egl,
        Api::OsMesa(_) => GlBackend::OsMesa,
    })
}

/// One off-screen GL context. MuJoCo draws into its own framebuffer object, so
/// the context needs no surface (EGL) and only a token buffer (OSMesa).
pub(crate) struct GlContext {
    api: &'static Api,
    handle: *mut c_void,
    egl_display: EGLDisplay,
    osmesa_buffer: Vec<u8>,
}

const OSMESA_SIDE: c_int = 16;

impl GlContext {
    pub(crate) fn new() -> Result<GlContext> {
        let api = api()?;
        match api {
            Api::Egl(egl) => {
                let (display, context) = egl.create().map_err(Error::Gl)?;
                Ok(GlContext {
                    api,
                    handle: context,
                    egl_display: display,
                    osmesa_buffer: Vec::new(),
                })
            }
            Api::OsMesa(osm) => {
                // SAFETY: plain constructor call; NULL share list.
                let ctx = unsafe {
                    (osm.create_context_ext)(OSMESA_RGBA, 24, 8, 0, std::ptr::null_mut())
                };
                if ctx.is_null() {
                    return Err(Error::Gl("OSMesaCreateContextExt failed".into()));
                }
                let buffer = vec![0u8; (OSMESA_SIDE * OSMESA_SIDE * 4) as usize];
                Ok(GlContext {
                    api,
                    handle: ctx,
                    egl_display: std::ptr::null_mut(),
                    osmesa_buffer: buffer,
                })
            }
        }
    }

    /// Makes this context current on the calling thread.
    pub(crate) fn make_current(&mut self) -> Result<()> {
        // SAFETY: handle and display were made by this api; the OSMesa buffer
        // is owned by self and has OSMESA_SIDE^2 RGBA pixels.
        let ok = unsafe {
            match self.api {
                Api::Egl(egl) => {
                    (egl.make_current)(
                        self.egl_display,
                        std::ptr::null_mut(),
                        std::ptr::null_mut(),
                        self.handle,
                    ) != 0
                }
                Api::OsMesa(osm) => {
                    let buf = self.osmesa_buffer.as_mut_ptr() as *mut c_void;
                    (osm.make_current)(self.handle, buf, GL_UNSIGNED_BYTE, OSMESA_SIDE, OSMESA_SIDE)
                        != 0
                }
            }
        };
        if ok {
            Ok(())
        } else {
            Err(Error::Gl("could not make the GL context current".into()))
        }
    }
}

impl Drop for GlContext {
    fn drop(&mut self) {
        // SAFETY: the handle was made by this api and is destroyed once.
        unsafe {
            match self.api {
                Api::Egl(egl) => {
                    (egl.make_current)(
                        self.egl_display,
                        std::ptr::null_mut(),
                        std::ptr::null_mut(),
                        std::ptr::null_mut(),
                    );
                    (egl.destroy_context)(self.egl_display, self.handle);
                }
                Api::OsMesa(osm) => (osm.destroy_context)(self.handle),
            }
        }
    }
}
