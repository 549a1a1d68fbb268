//! `a4t average --out OUT CKPT CKPT...`: the element-wise mean of checkpoints of one network
//! (stochastic weight averaging, Izmailov et al., UAI 2018; library:
//! `a4t_nets::checkpoint::Checkpoint::average`), e.g. the per-epoch checkpoints of a run at
//! a constant rate (configs/train/normals-swa.toml says how the shipped normals got theirs).
//! The result keeps the last checkpoint's configuration and metadata and names the files
//! it averages; it is written atomically.

use std::path::PathBuf;

/// Arguments of `a4t average`.
#[derive(clap::Args)]
pub struct Args {
    /// Checkpoints of one network (same tensors and shapes), at least two.
    #[arg(num_args = 2.., required = true)]
    pub checkpoints: Vec<PathBuf>,
    /// Where to write the averaged checkpoint.
    #[arg(long)]
    pub out: PathBuf,
}

/// Runs `a4t average`.
#[cfg(feature = "nets")]
pub fn run(args: Args) -> anyhow::Result<()> {
    use a4t_nets::checkpoint::Checkpoint;
    if let Some(same) = args.checkpoints.iter().find(|p| **p == args.out) {
        anyhow::bail!(
            "--out {} is one of the checkpoints to average: write the mean elsewhere",
            same.display()
        );
    }
    let checkpoints = args
        .checkpoints
        .iter()
        .map(Checkpoint::read)
        .collect::<Result<Vec<_>, _>>()?;
    let mean = Checkpoint::average(&checkpoints)?;
    mean.write_with_metadata(&[], &args.out)?;
    println!(
        "wrote {}: the mean of {} checkpoints",
        args.out.display(),
        checkpoints.len()
    );
    Ok(())
}

/// Without the `nets` feature there are no checkpoints to read.
#[cfg(not(feature = "nets"))]
pub fn run(_args: Args) -> anyhow::Result<()> {
    anyhow::bail!(super::NO_NETS)
}
