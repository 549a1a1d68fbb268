//! Prints the sensor statistics table (the same as `a4t synth --stats`):
//! `cargo run --release -p a4t_synth --example synth_stats -- N SEED [REAL_DIR]`.

fn main() -> Result<(), a4t_synth::SynthError> {
    let args: Vec<String> = std::env::args().collect();
    let n = args.get(1).and_then(|v| v.parse().ok()).unwrap_or(20);
    let seed = args.get(2).and_then(|v| v.parse().ok()).unwrap_or(1);
    let real = args.get(3).map(std::path::PathBuf::from);
    let cfg = a4t_synth::SynthConfig::default();
    print!(
        "{}",
        a4t_synth::stats::report(&cfg, seed, n, real.as_deref(), &|| {})?
    );
    Ok(())
}
