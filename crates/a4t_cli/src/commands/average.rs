//! `a4t average --out OUT CKPT CKPT...`: the element-wise mean of checkpoints of one network
//! (stochastic weight averaging, Izmailov et al., UAI 2018; library:
//! `a4t_nets::checkpoint::Checkpoint::average`), e.g. the per-epoch checkpoints a run at a
//! constant rate keeps with `[train] keep_epochs = true`
//! (configs/train/normals-crop-continue.toml; README "Networks" has what averaging its
//! epochs measured). The result keeps the last checkpoint's configuration and metadata and
//! names the files it averages; it is written atomically, never over one of its inputs.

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
    // The same file under another spelling counts too (where `--out` exists already).
    let same_file = |p: &PathBuf| {
        *p == args.out
            || matches!(
                (p.canonicalize(), args.out.canonicalize()),
                (Ok(a), Ok(b)) if a == b
            )
    };
    if let Some(same) = args.checkpoints.iter().find(|p| same_file(p)) {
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
