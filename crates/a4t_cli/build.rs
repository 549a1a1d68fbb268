//! Link flags so that the `a4t` binary finds libtorch at run time without LD_LIBRARY_PATH
//! when it is built with the `nets` feature (DESIGN.md, "libtorch through tch"): the same
//! rpath, and for CUDA builds the same `--no-as-needed -ltorch` (tch-rs issue #980), as
//! `crates/a4t_nets/build.rs` adds for that crate's own tests. Link arguments of a library's
//! build script do not reach the binaries of crates that use it, and torch-sys exports
//! `DEP_TCH_LIBTORCH_LIB` only to direct dependents, hence the optional torch-sys dependency.

use std::path::Path;

fn main() {
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    println!("cargo:rerun-if-env-changed=A4T_TORCH_CUDA");
    if std::env::var_os("CARGO_FEATURE_NETS").is_none() {
        return;
    }
    let Ok(lib) = std::env::var("DEP_TCH_LIBTORCH_LIB") else {
        return;
    };
    println!("cargo:rustc-link-arg=-Wl,-rpath,{lib}");
    let lib = Path::new(&lib);
    let cuda = match std::env::var("A4T_TORCH_CUDA").as_deref() {
        Ok("1") => true,
        Ok("0") => false,
        _ => lib.join("libtorch_cuda.so").exists() && lib.join("../../nvidia/cudnn/lib").is_dir(),
    };
    if cuda {
        println!("cargo:rustc-link-arg=-Wl,--no-as-needed");
        println!("cargo:rustc-link-arg=-ltorch");
        println!("cargo:rustc-link-arg=-Wl,--as-needed");
    }
}
