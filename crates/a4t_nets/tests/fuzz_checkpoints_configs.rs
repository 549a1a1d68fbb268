//! Seeded mutation fuzzing of the network crate's loaders (issue #13): training TOML files
//! and safetensors checkpoints, 300 mutants each (bit flips biased to the header, huge
//! length fields, truncations). Every load returns a value or an error naming the file;
//! nothing panics (libtorch's failed allocations included: sizes are bounded first).

use a4t_nets::checkpoint::Checkpoint;
use a4t_nets::infer::NormalsPredictor;
use a4t_nets::train::Task;
use a4t_nets::train::TrainConfig;
use a4t_nets::train::tasks::NormalsTask;
use std::path::Path;
use tch::Device;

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

fn mutate(original: &[u8], m: usize, rng: &mut Rng, header: usize) -> Vec<u8> {
    let mut b = original.to_vec();
    match m % 8 {
        7 => b.truncate(rng.below(b.len())),
        6 => {
            let at = rng.below(b.len().min(header));
            for x in b.iter_mut().skip(at).take(1 + rng.below(8)) {
                *x = if rng.below(2) == 0 { 0xFF } else { b'9' };
            }
        }
        _ => {
            for _ in 0..1 + rng.below(4) {
                let span = if rng.below(4) == 0 {
                    b.len()
                } else {
                    b.len().min(header)
                };
                let at = rng.below(span);
                b[at] ^= 1 << rng.below(8);
            }
        }
    }
    b
}

fn survives<T>(name: &str, m: usize, f: impl FnOnce() -> Result<T, String>) -> bool {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(Ok(_)) => true,
        Ok(Err(e)) => {
            assert!(
                e.contains(name),
                "{name} mutant {m}: the error names the file: {e}"
            );
            false
        }
        Err(_) => panic!("{name} mutant {m} panicked"),
    }
}

#[test]
fn training_configs_and_checkpoints_survive_mutants() {
    tch::set_num_threads(1);
    let dir = tempfile::tempdir().unwrap();
    let configs = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/train");
    let mut rng = Rng(0xC0FF_EE00_A4A4_0002);
    for name in ["normals.toml", "affordance.toml", "ci-boundaries.toml"] {
        let original = std::fs::read(configs.join(name)).unwrap();
        let path = dir.path().join(name);
        let mut refused = 0;
        for m in 0..300 {
            std::fs::write(&path, mutate(&original, m, &mut rng, original.len())).unwrap();
            if !survives(name, m, || {
                TrainConfig::load(&path).map_err(|e| e.to_string())
            }) {
                refused += 1;
            }
        }
        assert!(refused > 0, "{name}: no mutant refused");
    }

    // A tiny checkpoint written by the project's own code.
    let cfg = TrainConfig::load(&configs.join("ci-normals.toml")).unwrap();
    let task = NormalsTask::new(&cfg, Device::Cpu).unwrap();
    let ckpt = dir.path().join("tiny.safetensors");
    a4t_nets::checkpoint::save_checkpoint(
        task.var_store(),
        &cfg,
        &[(a4t_nets::train::trainer::META_TASK, "normals".into())],
        &ckpt,
    )
    .unwrap();
    assert!(NormalsPredictor::load(&ckpt, Device::Cpu).is_ok());
    let original = std::fs::read(&ckpt).unwrap();
    // The header: 8 bytes of length, then JSON (names, dtypes, shapes, offsets, metadata).
    let header = 8 + u64::from_le_bytes(original[..8].try_into().unwrap()) as usize;
    let path = dir.path().join("mutant.safetensors");
    let mut loaded = 0;
    for m in 0..300 {
        std::fs::write(&path, mutate(&original, m, &mut rng, header)).unwrap();
        let name = "mutant.safetensors";
        survives(name, m, || {
            Checkpoint::read(&path).map_err(|e| e.to_string())
        });
        if survives(name, m, || {
            NormalsPredictor::load(&path, Device::Cpu).map_err(|e| e.to_string())
        }) {
            loaded += 1;
        }
    }
    eprintln!("{loaded} of 300 checkpoint mutants still load");
}
