//! Seeded mutation fuzzing of every loader (issue #13): a few hundred mutants of a valid file
//! per format — bits flipped, biased to the header where sizes and offsets live, bytes
//! overwritten with 0xFF (huge lengths), truncations — each read must return (an image or an
//! error) without a panic, and the process's peak virtual memory stays bounded, so no header
//! made a loader allocate what the file cannot justify. Deterministic (fixed xorshift seed);
//! the whole run takes seconds. Alone in its test binary, so that the peak is its own.
//! Longer, coverage-guided runs: `fuzz/README.md`.

use a4t_core::pointcloud::PointCloud;
use a4t_core::{DepthMap, ImageSize, Intrinsics, LabelMap, NormalMap, RgbImage};
use a4t_io::{exr, hdf5, intrinsics, npy, ply, png};
use std::path::Path;

/// A fixed pseudo-random sequence (xorshift64*), so a failing mutant reproduces.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

/// One mutant of `original`: mutation kind chosen by `m`.
fn mutate(original: &[u8], m: usize, rng: &mut Rng) -> Vec<u8> {
    let mut b = original.to_vec();
    match m % 8 {
        7 => b.truncate(rng.below(b.len())),
        6 => {
            // A run of 0xFF: a length or dimension field turned huge.
            let at = rng.below(b.len().min(256));
            for x in b.iter_mut().skip(at).take(1 + rng.below(8)) {
                *x = 0xFF;
            }
        }
        _ => {
            for _ in 0..1 + rng.below(4) {
                let span = if rng.below(4) == 0 {
                    b.len()
                } else {
                    b.len().min(128)
                };
                let at = rng.below(span);
                b[at] ^= 1 << rng.below(8);
            }
        }
    }
    b
}

/// CRC-32 (ISO-HDLC, PNG's chunk checksum; PNG spec 1.2 §15, bitwise form).
fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}

/// Recomputes every PNG chunk's CRC, so that a mutant reaches the decoder instead of
/// stopping at the checksum.
fn fix_png_crcs(b: &mut [u8]) {
    let mut at = 8;
    while at + 12 <= b.len() {
        let len = u32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]]) as usize;
        let Some(end) = (at + 8).checked_add(len).filter(|&e| e + 4 <= b.len()) else {
            return;
        };
        let crc = crc32(&b[at + 4..end]).to_be_bytes();
        b[end..end + 4].copy_from_slice(&crc);
        at = end + 4;
    }
}

/// Peak virtual memory of this process (VmPeak), bytes.
fn vm_peak() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmPeak:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<u64>().ok())
        .map_or(0, |kb| kb * 1024)
}

type Loader = fn(&Path) -> Result<(), String>;

fn ok<T, E: std::fmt::Display>(r: Result<T, E>) -> Result<(), String> {
    r.map(|_| ()).map_err(|e| e.to_string())
}

#[test]
fn every_loader_survives_mutants_without_panic_or_memory_bomb() {
    let dir = tempfile::tempdir().unwrap();
    let size = ImageSize::new(23, 17);
    let depth = DepthMap::from_fn(size, |y, x| [0.5 + 0.01 * (x + y) as f32]);
    let normals = NormalMap::from_fn(size, |y, x| [0.1 * x as f32, -0.05 * y as f32, -1.0]);
    let rgb = RgbImage::from_fn(size, |y, x| [x as u8 * 9, y as u8 * 13, 77]);
    let labels = LabelMap::from_fn(size, |y, x| [((x + y) % 4) as u8]);
    let k = Intrinsics::d415_like(size);
    let seeds = dir.path().join("seeds");
    std::fs::create_dir_all(&seeds).unwrap();
    let p = |n: &str| seeds.join(n);
    png::write_depth_u16(&p("depth.png"), &depth, 4000.0).unwrap();
    png::write_rgb(&p("rgb.png"), &rgb).unwrap();
    png::write_labels(&p("labels.png"), &labels).unwrap();
    exr::write_depth(&p("depth.exr"), &depth).unwrap();
    exr::write_rgb_f32(&p("normals.exr"), &normals).unwrap();
    npy::write_f32(
        &p("normals.npy"),
        &npy::NpyArray {
            shape: vec![17, 23, 3],
            data: normals.as_slice().to_vec(),
        },
    )
    .unwrap();
    ply::write_ply(
        &p("cloud.ply"),
        &PointCloud::from_depth(&depth, &k, Some(&rgb), Some(&normals)),
    )
    .unwrap();
    intrinsics::save_intrinsics(&p("k.json"), &k).unwrap();
    intrinsics::write_open3d_json(&p("open3d.json"), &k).unwrap();
    std::fs::write(
        p("camera_intrinsics.yaml"),
        "# Camera Intrinsic Parameters\ncamera_name: 'D435'\nxres: 23  # Image Width\nyres: 17\nfx: 15.2\nfy: 15.2\ncx: 11.5\ncy: 8.5\n",
    )
    .unwrap();
    let h5 = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/hdf5");
    std::fs::copy(h5.join("chunked_gzip_shuffle_fletcher.h5"), p("normals.h5")).unwrap();
    let cases: Vec<(&str, Loader)> = vec![
        ("depth.png", |f| ok(png::read_depth_u16(f, 4000.0))),
        ("depth.png", |f| ok(png::read_u16(f))),
        ("rgb.png", |f| ok(png::read_rgb(f))),
        ("rgb.png", |f| ok(png::read_rgb8_strict(f))),
        ("labels.png", |f| ok(png::read_labels(f))),
        ("depth.exr", |f| ok(exr::read_depth(f))),
        ("normals.exr", |f| ok(exr::read_rgb_f32(f))),
        ("normals.npy", |f| ok(npy::read_f32(f))),
        ("cloud.ply", |f| ok(ply::read_ply(f))),
        ("k.json", |f| ok(intrinsics::load_intrinsics(f))),
        ("open3d.json", |f| ok(intrinsics::read_open3d_json(f))),
        ("camera_intrinsics.yaml", |f| {
            ok(intrinsics::load_intrinsics(f))
        }),
        ("normals.h5", |f| ok(hdf5::read_f32(f, "/result"))),
    ];
    let before = vm_peak();
    let mut rng = Rng(0x5EED_F022_A4A4_0001);
    let mutants = dir.path().join("mutants");
    std::fs::create_dir_all(&mutants).unwrap();
    let mut report = Vec::new();
    for (name, load) in &cases {
        let original = std::fs::read(p(name)).unwrap();
        assert!(
            load(&p(name)).is_ok(),
            "{name}: the seed file itself must load"
        );
        let (mut loaded, mut refused) = (0, 0);
        for m in 0..300 {
            let mut bytes = mutate(&original, m, &mut rng);
            if name.ends_with(".png") && m % 2 == 0 {
                fix_png_crcs(&mut bytes);
            }
            let path = mutants.join(name);
            std::fs::write(&path, &bytes).unwrap();
            match std::panic::catch_unwind(|| load(&path)) {
                Ok(Ok(())) => loaded += 1,
                Ok(Err(e)) => {
                    refused += 1;
                    assert!(
                        e.contains(name),
                        "{name} mutant {m}: the error names the file: {e}"
                    );
                }
                Err(_) => panic!(
                    "{name} mutant {m} panicked (bytes kept in {})",
                    path.display()
                ),
            }
        }
        report.push(format!("{name}: {loaded} loaded, {refused} refused"));
        // Every format has some mutants that must fail (truncations at least).
        assert!(refused > 0, "{name}: no mutant was refused");
    }
    let grown = vm_peak().saturating_sub(before);
    eprintln!(
        "{}\npeak virtual memory grew by {} MB",
        report.join("\n"),
        grown >> 20
    );
    assert!(
        grown < 3 << 30,
        "a mutant made a loader reserve {} MB",
        grown >> 20
    );
}
