//! `a4t synth --shard K/N` with `--merge-shards`, and `a4t eval depth|manipulation --shard
//! K/N` with `a4t eval merge`, through the binary (issue #14 "Scale out"): shards run in any order give exactly
//! the files of one run; a missing shard is refused by name. Oracle inputs only, so these
//! run in the build without networks too.

mod common;

use common::{a4t, stderr};
use std::path::Path;

fn files_of(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let rel = p.strip_prefix(dir).unwrap().display().to_string();
                out.push((rel, std::fs::read(&p).unwrap()));
            }
        }
    }
    out.sort();
    out
}

fn ok(args: &[&str]) {
    let o = a4t(args);
    assert!(o.status.success(), "{args:?}: {}", stderr(&o));
}

const SYNTH: [&str; 8] = [
    "--scenes", "30", "--seed", "11", "--width", "160", "--height", "90",
];

#[test]
fn test_sharded_synth_and_eval_equal_one_run() {
    let tmp = tempfile::tempdir().unwrap();
    let (one, sharded) = (tmp.path().join("one"), tmp.path().join("sharded"));
    let (one_s, sharded_s) = (one.display().to_string(), sharded.display().to_string());
    ok(&[&["synth", "--out", &one_s][..], &SYNTH].concat());
    for k in ["3/4", "1/4", "0/4"] {
        ok(&[&["synth", "--out", &sharded_s, "--shard", k][..], &SYNTH].concat());
    }
    let o = a4t(&["synth", "--out", &sharded_s, "--merge-shards"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("shard 2/4 has not been written"),
        "{}",
        stderr(&o)
    );
    ok(&[
        &["synth", "--out", &sharded_s, "--shard", "2/4"][..],
        &SYNTH,
    ]
    .concat());
    ok(&["synth", "--out", &sharded_s, "--merge-shards"]);
    assert_eq!(
        files_of(&one),
        files_of(&sharded),
        "merged shards = one run"
    );

    // The validation split (6 scenes) in one run and in 4 shards.
    let (t1, t4) = (tmp.path().join("t1"), tmp.path().join("t4"));
    let (t1_s, t4_s) = (t1.display().to_string(), t4.display().to_string());
    let eval = [
        "eval", "depth", "--data", &one_s, "--split", "val", "--panels", "0",
    ];
    ok(&[&eval[..], &["--out", &t1_s]].concat());
    for k in ["2/4", "0/4", "3/4"] {
        ok(&[&eval[..], &["--out", &t4_s, "--shard", k]].concat());
    }
    let o = a4t(&["eval", "merge", "--out", &t4_s]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("shard 1/4 of table_ii has not been written"),
        "{}",
        stderr(&o)
    );
    ok(&[&eval[..], &["--out", &t4_s, "--shard", "1/4"]].concat());
    ok(&["eval", "merge", "--out", &t4_s]);
    assert_eq!(
        files_of(&t1),
        files_of(&t4),
        "merged tables = one run's tables"
    );
}
