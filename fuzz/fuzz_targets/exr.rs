//! libFuzzer target: a4t's exr reader on arbitrary bytes (fuzz/README.md).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // The readers take paths (they name the file in their errors): one file per process.
    let p = std::env::temp_dir().join(format!("a4t-fuzz-{}.exr", std::process::id()));
    if std::fs::write(&p, data).is_ok() {
        let _ = a4t_io::exr::read_depth(&p); let _ = a4t_io::exr::read_rgb_f32(&p);
    }
});
