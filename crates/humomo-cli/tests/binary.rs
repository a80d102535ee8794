//! The standalone `humomo` executable as a user runs it: exit statuses, JSON on stdout, and the
//! hand-over of the Python subcommands to `$HUMOMO_PYTHON -m humomo` (src/main.rs).
//!
//! Building these tests also builds `target/debug/humomo` with the feature set of
//! `cargo test --workspace --exclude humomo-py`, which pytest's `cli_binary` fixture reuses.

use std::path::PathBuf;
use std::process::{Command, Output};

fn exe() -> Command {
    Command::new(env!("CARGO_BIN_EXE_humomo"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("humomo-cli-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn text(o: &Output) -> (String, String) {
    (String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn help_lists_every_subcommand() {
    let o = exe().arg("--help").output().unwrap();
    assert_eq!(o.status.code(), Some(0));
    let (out, _) = text(&o);
    for sub in ["dtw", "data", "predict", "activemocap", "longterm", "demo", "plot", "train", "eval", "feedback"] {
        assert!(out.lines().any(|l| l.trim_start().starts_with(sub)), "`{sub}` missing from --help:\n{out}");
    }
}

#[test]
fn dtw_of_two_npy_files_is_json_and_matches_the_kernel() {
    let dir = scratch("dtw");
    let a = ndarray::Array2::from_shape_fn((7, 3), |(i, j)| (i * 3 + j) as f64 * 0.5);
    let b = ndarray::Array2::from_shape_fn((5, 3), |(i, j)| ((i + 1) * (j + 2)) as f64);
    ndarray_npy::write_npy(dir.join("a.npy"), &a).unwrap();
    ndarray_npy::write_npy(dir.join("b.npy"), &b).unwrap();
    let o = exe().arg("dtw").arg(dir.join("a.npy")).arg(dir.join("b.npy")).arg("--path").output().unwrap();
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let x = humomo_core::Seq::new("a", a.as_slice().unwrap(), 7, 3).unwrap();
    let y = humomo_core::Seq::new("b", b.as_slice().unwrap(), 5, 3).unwrap();
    let (cost, path) = humomo_core::dtw_path(&x, &y, None).unwrap();
    assert_eq!(v["dtw"].as_f64().unwrap(), cost);
    assert_eq!(v["path"].as_array().unwrap().len(), path.len());
    assert_eq!(v["shape_a"], serde_json::json!([7, 3]));
    // A file that is not there, and a bad flag: status 2 and the name on stderr, nothing on stdout.
    let o = exe().arg("dtw").arg(dir.join("a.npy")).arg(dir.join("missing.npy")).output().unwrap();
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(2));
    assert!(out.is_empty() && err.contains("missing.npy"), "{err}");
    let o = exe().args(["dtw", "--band", "x"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    std::fs::remove_dir_all(dir).unwrap();
}

#[cfg(unix)]
#[test]
fn python_subcommands_are_handed_to_humomo_python_with_their_arguments_and_status() {
    use std::os::unix::fs::PermissionsExt;
    let dir = scratch("py");
    // A stand-in interpreter: records its arguments and exits with status 3.
    let script = dir.join("python");
    let log = dir.join("args.txt");
    std::fs::write(&script, format!("#!/bin/sh\nprintf '%s\\n' \"$@\" > '{}'\nexit 3\n", log.display())).unwrap();
    std::fs::set_permissions(&script, std::fs::Permissions::from_mode(0o755)).unwrap();
    let o = exe().env("HUMOMO_PYTHON", &script).args(["train", "shortterm", "--epochs", "2", "--", "x y"]).output().unwrap();
    assert_eq!(o.status.code(), Some(3), "{:?}", text(&o));
    let args = std::fs::read_to_string(&log).unwrap();
    assert_eq!(args.lines().collect::<Vec<_>>(), ["-m", "humomo", "train", "shortterm", "--epochs", "2", "--", "x y"]);
    // An interpreter that cannot be started: status 2 and a message naming HUMOMO_PYTHON.
    let o = exe().env("HUMOMO_PYTHON", dir.join("nope")).args(["plot", "--help"]).output().unwrap();
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(2));
    assert!(err.contains("HUMOMO_PYTHON") && err.contains("humomo plot"), "{err}");
    std::fs::remove_dir_all(dir).unwrap();
}
