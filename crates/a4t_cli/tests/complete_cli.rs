//! `a4t complete native` through the binary on a real ClearGrasp frame (issue #13 item 7:
//! ClearGrasp's own `camera_intrinsics.yaml` was refused as "expected value at line 1").

mod common;

use common::{a4t, repo_file, stderr};

#[test]
fn test_complete_native_reads_cleargrasps_intrinsics_yaml() {
    let real = "../shared/data/cleargrasp-real-d435";
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("completed.exr");
    let args = |intrinsics: &str, out: &str| {
        vec![
            "complete".to_string(),
            "native".into(),
            "--depth".into(),
            repo_file(&format!("{real}/000000080-transparent-depth-img.exr")),
            "--normals".into(),
            repo_file(&format!("{real}/000000080-normals.exr")),
            "--normals-convention".into(),
            "cleargrasp".into(),
            "--intrinsics".into(),
            intrinsics.to_string(),
            "--out".into(),
            out.to_string(),
        ]
    };
    let yaml = repo_file(&format!("{real}/camera_intrinsics.yaml"));
    let argv = args(&yaml, &out.display().to_string());
    let o = a4t(&argv.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(o.status.success(), "{}", stderr(&o));
    let depth = a4t_io::exr::read_depth(&out).unwrap();
    assert_eq!((depth.width(), depth.height()), (1280, 720));

    // Broken intrinsics: one clear message naming the file, no output.
    let bad = tmp.path().join("k.json");
    std::fs::write(
        &bad,
        r#"{"width":1280,"height":720,"fx":0,"fy":921,"cx":642,"cy":359}"#,
    )
    .unwrap();
    let out2 = tmp.path().join("never.exr");
    let argv = args(&bad.display().to_string(), &out2.display().to_string());
    let o = a4t(&argv.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("k.json") && e.contains("fx = 0"), "{e}");
    assert_eq!(e.matches("invalid intrinsics").count(), 1, "{e}");
    assert!(!out2.exists());
}
