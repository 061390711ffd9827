//! Links Debian's MuJoCo 2.2.2 (`libmujoco-dev`). The bindings themselves are
//! committed (`src/sim/mujoco/ffi.rs`), so building needs no libclang.

use std::path::Path;

fn main() {
    println!("cargo:rerun-if-env-changed=MUJOCO_LIB_DIR");
    let dirs: Vec<String> = match std::env::var("MUJOCO_LIB_DIR") {
        Ok(dir) => vec![dir],
        Err(_) => [
            "/usr/lib/x86_64-linux-gnu",
            "/usr/lib/aarch64-linux-gnu",
            "/usr/lib",
            "/usr/local/lib",
        ]
        .iter()
        .map(|s| s.to_string())
        .collect(),
    };
    let Some(dir) = dirs
        .iter()
        .find(|d| Path::new(d).join("libmujoco.so").exists())
    else {
        panic!(
            "\n\nedgegrasp: libmujoco.so (MuJoCo 2.2.2) not found in {dirs:?}.\n\
             Run scripts/install-deps (it installs Debian's libmujoco-dev), \
             or set MUJOCO_LIB_DIR to the folder holding libmujoco.so.\n\n"
        );
    };
    println!("cargo:rustc-link-search=native={dir}");
    println!("cargo:rustc-link-lib=dylib=mujoco");
}
