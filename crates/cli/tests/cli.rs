//! The `foresee` binary end to end on small inputs built here.
#![allow(clippy::unwrap_used)]

use std::process::Command;

fn foresee() -> Command {
    Command::new(env!("CARGO_BIN_EXE_foresee"))
}

#[test]
fn help_lists_commands() {
    let out = foresee().arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    for cmd in ["demo", "dataset", "config"] {
        assert!(text.contains(cmd), "--help should list '{cmd}':\n{text}");
    }
}

#[test]
fn dataset_stats_on_a_root_without_runs_fails_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let out = foresee().args(["dataset", "stats"]).arg(dir.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("no 'runs/' folder"), "{err}");
}

#[test]
fn config_show_prints_sections_and_rejects_unknown_fields() {
    let out = foresee().args(["config", "show"]).output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(text.contains("[dataset]"), "{text}");
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "[dataset]\nframe_rate = 3\n").unwrap();
    let out = foresee().args(["config", "show", "--config"]).arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("bad.toml") && err.contains("frame_rate"), "{err}");
    let out = foresee().args(["config", "show", "nosuch"]).output().unwrap();
    assert!(!out.status.success());
}
