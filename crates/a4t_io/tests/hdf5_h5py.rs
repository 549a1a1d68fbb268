//! The HDF5 reader on files written by h5py itself (`scripts/make_hdf5_fixtures.py`; the
//! files are committed). Values are recomputed here from the script's formula, and the
//! ClearGrasp normals are compared with numpy's own `.npy` of the same array.

use a4t_io::{hdf5, npy};
use std::path::{Path, PathBuf};

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/hdf5")
        .join(name)
}

/// The script's formula: element i in C order is ((37 i) mod 101) / 8 - 6.
fn expected(n: usize) -> Vec<f32> {
    (0..n)
        .map(|i| ((37 * i) % 101) as f32 / 8.0 - 6.0)
        .collect()
}

fn read(name: &str, dataset: &str) -> Result<npy::NpyArray, String> {
    hdf5::read_f32(&fixture(name), dataset).map_err(|e| e.to_string())
}

#[test]
fn every_layout_h5py_writes_by_default_reads_exactly() {
    for name in [
        "default_f32.h5",
        "chunked_gzip_shuffle_fletcher.h5",
        "chunked_plain.h5",
        "latest_f32.h5",
        "f64_big_endian.h5",
    ] {
        let a = read(name, "/result").unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(a.shape, vec![3, 13, 17], "{name}");
        assert_eq!(a.data, expected(3 * 13 * 17), "{name}");
    }
    // The dataset name without its leading slash, and nested paths.
    assert_eq!(read("default_f32.h5", "result").unwrap().data.len(), 663);
    let nested = read("many_members.h5", "/nested/deeper/result").unwrap();
    assert_eq!(nested.data, expected(663));
    let compact = read("compact.h5", "/result").unwrap();
    assert_eq!(compact.shape, vec![4, 6]);
    assert_eq!(compact.data, expected(24));
}

#[test]
fn integers_and_wide_groups_read() {
    let a = read("int16.h5", "/result").unwrap();
    assert_eq!(a.shape, vec![7, 5]);
    let want: Vec<f32> = (0..35).map(|i| (i % 200 - 100) as f32).collect();
    assert_eq!(a.data, want);
    // 60 members span several symbol table nodes of the root's B-tree.
    for k in [0usize, 7, 8, 31, 59] {
        let d = read("many_members.h5", &format!("d{k:02}")).unwrap();
        assert_eq!(d.data, vec![k as f32; 2], "d{k:02}");
    }
    let names = hdf5::root_names(&fixture("many_members.h5")).unwrap();
    assert_eq!(names.len(), 61);
    assert!(names.contains(&"nested".to_string()));
}

#[test]
fn cleargrasps_normals_file_equals_numpys_array() {
    let npy_path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../../shared/data/depth2depth-reference/000000080_256x144/normals-cleargrasp-convention.npy");
    let from_npy = npy::read_f32(&npy_path).unwrap();
    let from_h5 = read("cleargrasp_normals_000000080_256x144.h5", "/result").unwrap();
    assert_eq!(from_npy.shape, vec![144, 256, 3]);
    assert_eq!(from_h5.shape, vec![3, 144, 256]);
    let plane = 144 * 256;
    for p in 0..plane {
        for c in 0..3 {
            let (a, b) = (from_npy.data[p * 3 + c], from_h5.data[c * plane + p]);
            assert!(
                a == b || (a.is_nan() && b.is_nan()),
                "pixel {p} channel {c}"
            );
        }
    }
}

#[test]
fn what_is_not_supported_is_refused_by_name() {
    let cases = [
        ("lzf.h5", "/result", "lzf filter"),
        ("latest_chunked_gzip.h5", "/result", "chunk index"),
        ("group_only.h5", "/result", "not a dataset"),
        (
            "default_f32.h5",
            "/normals",
            "no 'normals' in group '/' (it holds: result)",
        ),
    ];
    for (name, dataset, says) in cases {
        let e = read(name, dataset).expect_err(name);
        assert!(e.contains(says), "{name}: {e}");
        assert!(e.contains(name), "{name}: the error names the file: {e}");
    }
}

/// Seeded mutants of every fixture (bytes flipped, biased to the first kilobyte where the
/// superblock and headers live, and truncations): never a panic, never an allocation
/// beyond what the file can justify (the reader bounds it by `MAX_HDF5_BYTES`).
#[test]
fn mutated_files_give_errors_not_panics() {
    let dir = tempfile::tempdir().unwrap();
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = move || {
        // xorshift64*: a fixed sequence, so a failure reproduces.
        state ^= state >> 12;
        state ^= state << 25;
        state ^= state >> 27;
        state.wrapping_mul(0x2545_F491_4F6C_DD1D)
    };
    let mut decoded = 0;
    for name in [
        "default_f32.h5",
        "chunked_gzip_shuffle_fletcher.h5",
        "latest_f32.h5",
        "many_members.h5",
        "compact.h5",
    ] {
        let original = std::fs::read(fixture(name)).unwrap();
        for m in 0..150 {
            let mut bytes = original.clone();
            if m % 10 == 9 {
                bytes.truncate((next() as usize) % bytes.len());
            } else {
                for _ in 0..1 + next() % 4 {
                    let span = if next() % 4 == 0 {
                        bytes.len()
                    } else {
                        1024.min(bytes.len())
                    };
                    let at = (next() as usize) % span;
                    bytes[at] ^= 1 << (next() % 8);
                }
            }
            let path = dir.path().join(format!("m{m}.h5"));
            std::fs::write(&path, &bytes).unwrap();
            let result = std::panic::catch_unwind(|| hdf5::read_f32(&path, "/result"));
            match result {
                Ok(Ok(_)) => decoded += 1,
                Ok(Err(_)) => {}
                Err(_) => panic!("{name} mutant {m} panicked"),
            }
        }
    }
    // Some flips land in data or padding and still decode; most do not.
    assert!(decoded > 0);
}
