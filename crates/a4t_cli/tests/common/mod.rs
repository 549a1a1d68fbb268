//! Helpers shared by the CLI's integration tests: run the built binary, read its output.
#![allow(dead_code)] // each test file uses its own subset

use std::path::Path;
use std::process::{Command, Output};

/// Runs the `a4t` binary of this build with `args`.
pub fn a4t(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_a4t"))
        .args(args)
        .output()
        .expect("the a4t binary runs")
}

/// Its standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Its standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A path in the repository, as a string argument.
pub fn repo_file(rel: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(rel)
        .display()
        .to_string()
}
