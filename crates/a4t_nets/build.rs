//! Link flags so that binaries, tests and doctests of this crate find libtorch at run time
//! without LD_LIBRARY_PATH (DESIGN.md, "libtorch through tch").
//!
//! torch-sys passes its rpath only to its own C++ step; `DEP_TCH_LIBTORCH_LIB` (exported by
//! torch-sys through `links = "tch"`) is the folder holding libtorch_cpu.so.
//!
//! For CUDA, `-ltorch` must survive `--as-needed`, otherwise libtorch_cuda is dropped and CUDA
//! is never seen (tch-rs issue #980). That pulls in libtorch_cuda.so and its cuDNN/cuBLAS
//! dependencies, which the lean CPU install (`scripts/setup-libtorch.sh` without `--full`)
//! does not have, so the flags are added only when the wheel's cuDNN is installed beside it
//! (`site-packages/nvidia/cudnn/lib`). `A4T_TORCH_CUDA=0|1` overrides the detection.

use std::path::Path;

fn main() {
    println!("cargo:rerun-if-env-changed=DEP_TCH_LIBTORCH_LIB");
    println!("cargo:rerun-if-env-changed=A4T_TORCH_CUDA");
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
