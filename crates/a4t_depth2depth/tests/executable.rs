//! The `depth2depth` executable as ClearGrasp runs it: its own argv, HDF5 normals written by
//! h5py, exit status 255, and depth2depth's output on the shared reference fixture.

use std::path::{Path, PathBuf};
use std::process::Command;

fn shared(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/depth2depth-reference/000000080_256x144")
        .join(name)
}

fn h5_normals() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../a4t_io/tests/fixtures/hdf5/cleargrasp_normals_000000080_256x144.h5")
}

/// ClearGrasp's call (`api/depth_completion_api.py`) on the 256x144 fixture.
fn cleargrasp_argv(out: &Path, normals: &Path) -> Vec<String> {
    let mut v: Vec<String> = vec![
        shared("input-depth.png").display().to_string(),
        out.display().to_string(),
    ];
    for (k, val) in [
        ("-xres", "256"),
        ("-yres", "144"),
        ("-fx", "185"),
        ("-fy", "185"),
        ("-cx", "128"),
        ("-cy", "72"),
        ("-inertia_weight", "1000"),
        ("-smoothness_weight", "0.001"),
        ("-tangent_weight", "1"),
    ] {
        v.push(k.into());
        v.push(val.into());
    }
    v.push("-input_normals".into());
    v.push(normals.display().to_string());
    v.push("-input_tangent_weight".into());
    v.push(shared("weight-gtbound.png").display().to_string());
    v
}

fn read_u16(p: &Path) -> Vec<u16> {
    a4t_io::png::read_u16(p).unwrap().as_slice().to_vec()
}

#[test]
fn clear_grasps_call_with_hdf5_normals_reproduces_depth2depth() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.png");
    let status = Command::new(env!("CARGO_BIN_EXE_depth2depth"))
        .args(cleargrasp_argv(&out, &h5_normals()))
        .status()
        .unwrap();
    assert_eq!(status.code(), Some(255), "depth2depth's success status");
    let ours = read_u16(&out);
    let theirs = read_u16(&shared("depth2depth-output-wgtbound.png"));
    let mask = a4t_io::png::read_labels(&shared("mask.png")).unwrap();
    let (mut masked, mut exact) = (0usize, 0usize);
    for (i, &m) in mask.as_slice().iter().enumerate() {
        if m != 0 {
            masked += 1;
            exact += (ours[i] == theirs[i]) as usize;
        }
    }
    // As `a4t complete depth2depth` on the same fixture (solver_depth2depth.rs): all but one.
    assert!(masked > 4000);
    assert!(exact + 1 >= masked, "{exact} of {masked} mask pixels exact");
}

#[test]
fn exit_zero_flag_and_errors_name_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.png");
    let mut argv = cleargrasp_argv(&out, &h5_normals());
    argv.insert(0, "--exit-zero".into());
    let status = Command::new(env!("CARGO_BIN_EXE_depth2depth"))
        .args(&argv)
        .status()
        .unwrap();
    assert_eq!(status.code(), Some(0));
    let missing = dir.path().join("no-such-normals.h5");
    let run = Command::new(env!("CARGO_BIN_EXE_depth2depth"))
        .args(cleargrasp_argv(&dir.path().join("o2.png"), &missing))
        .output()
        .unwrap();
    assert_eq!(run.status.code(), Some(1));
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("no-such-normals.h5"), "{err}");
    assert!(!dir.path().join("o2.png").exists(), "no output on error");
}

/// The point of this binary: it does not link libtorch (ClearGrasp pays its load per frame).
#[test]
fn the_executable_needs_no_libtorch() {
    let bytes = std::fs::read(env!("CARGO_BIN_EXE_depth2depth")).unwrap();
    for lib in [&b"libtorch"[..], b"libc10"] {
        assert!(
            !bytes.windows(lib.len()).any(|w| w == lib),
            "depth2depth names {}",
            String::from_utf8_lossy(lib)
        );
    }
}
