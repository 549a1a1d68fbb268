//! Arguments shared by several commands: which split of an `a4t synth` dataset, and
//! where the networks' inputs come from.

use a4t_io::dataset::{Dataset, SceneId, Split};
use anyhow::{Context, bail};
use std::path::Path;

/// Which split of the dataset.
#[derive(Clone, Copy, Debug, clap::ValueEnum)]
pub enum SplitArg {
    /// Training scenes.
    Train,
    /// Validation scenes.
    Val,
    /// Test scenes.
    Test,
}

impl From<SplitArg> for Split {
    fn from(split: SplitArg) -> Self {
        match split {
            SplitArg::Train => Split::Train,
            SplitArg::Val => Split::Val,
            SplitArg::Test => Split::Test,
        }
    }
}

/// Opens the dataset at `dir` and lists the scenes of `split`, at most `limit` of them;
/// an error names the folder, or the split when it has no scenes. Shared by every
/// `a4t eval` subcommand.
pub fn open_split(
    dir: &Path,
    split: SplitArg,
    limit: Option<usize>,
) -> anyhow::Result<(Dataset, Split, Vec<SceneId>)> {
    let ds = Dataset::open(dir).with_context(|| format!("opening dataset {}", dir.display()))?;
    let split = Split::from(split);
    let mut ids = ds.ids(split);
    if let Some(n) = limit {
        ids.truncate(n);
    }
    if ids.is_empty() {
        bail!("split {split:?} of {} has no scenes", dir.display());
    }
    Ok((ds, split, ids))
}

/// Where the affordances, normals and boundaries come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum InputsArg {
    /// The dataset's ground truth.
    Oracle,
    /// The networks' predictions (`--predict` says which), after the oracle table.
    Predicted,
}
