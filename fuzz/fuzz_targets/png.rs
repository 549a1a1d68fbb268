//! libFuzzer target: a4t's png reader on arbitrary bytes (fuzz/README.md).
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // The readers take paths (they name the file in their errors): one file per process.
    let p = std::env::temp_dir().join(format!("a4t-fuzz-{}.png", std::process::id()));
    if std::fs::write(&p, data).is_ok() {
        let _ = a4t_io::png::read_u16(&p); let _ = a4t_io::png::read_rgb(&p); let _ = a4t_io::png::read_labels(&p);
    }
});
