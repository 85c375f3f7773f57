//! `foresee map build` and `foresee annotate` on a tiny simulated building.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::Path;
use std::process::{Command, Output};

fn foresee(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_foresee")).args(args).output().expect("run foresee")
}

fn ok(args: &[&str]) -> String {
    let out = foresee(args);
    assert!(out.status.success(), "foresee {args:?} failed:\n{}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn record(root: &Path, kind: &str, seed: &str, duration: &str) -> String {
    let out = ok(&[
        "sim",
        "record",
        "--kind",
        kind,
        "--seed",
        seed,
        "--duration",
        duration,
        "--out",
        root.to_str().unwrap(),
        "--json",
    ]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    v["session"].as_str().unwrap().to_string()
}

#[test]
fn map_build_then_annotate_with_eval() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().to_str().unwrap();
    let mapping = record(dir.path(), "mapping", "1", "8");
    let crowd = record(dir.path(), "crowd", "2", "2");

    // No map yet: a clear error.
    let out = foresee(&["annotate", root, "--quiet"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("foresee map build"), "{err}");

    let built = ok(&["map", "build", root, "--mapping", &mapping, "--ray-every", "2", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&built).unwrap();
    assert_eq!(v["skipped"], false);
    assert!(v["ground_points"].as_u64().unwrap() > 1000);
    let again = ok(&["map", "build", root, "--mapping", &mapping]);
    assert!(again.contains("skipped"), "{again}");

    // Default sessions: all but the map's own; a missing session fails alone.
    let out = ok(&["annotate", root, "--eval", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&out).unwrap();
    let sessions = v["sessions"].as_array().unwrap();
    assert_eq!(sessions.len(), 1);
    assert_eq!(sessions[0]["session"], crowd.as_str());
    assert_eq!(sessions[0]["outcome"]["status"], "annotated");
    let overall = &v["eval"]["overall"];
    let iou = |name: &str| {
        overall["classes"].as_array().unwrap().iter().find(|c| c["label"] == name).unwrap()["iou"].as_f64().unwrap()
    };
    assert!(iou("ground") > 0.9, "{overall}");
    assert!(iou("dynamic") > 0.5, "{overall}");
    // what the pipeline can know: the mapping session's world says where furniture stood
    let s0 = &v["eval"]["sessions"][0];
    assert_eq!(s0["movable_knowable"]["label"], "movable", "{s0}");
    assert!(s0["never_absent_movable"].is_u64(), "{s0}");

    // the paper's parameters, as a preset that no config file can be mixed with
    let out = foresee(&["annotate", root, "--paper", "--config", "x.toml"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot be used with"));
    let paper: serde_json::Value =
        serde_json::from_str(&ok(&["annotate", root, "--paper", "--force", "--eval", "--json"])).unwrap();
    assert_eq!(paper["sessions"][0]["outcome"]["status"], "annotated");

    let out = foresee(&["annotate", root, "--sessions", &format!("{crowd},nope")]);
    assert!(!out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("skipped") && text.contains("FAILED") && text.contains("no session named 'nope'"), "{text}");
}

#[test]
fn annotate_without_a_map_says_where_it_looked_and_how_to_build_one() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("runs")).unwrap();
    let root = dir.path().to_str().unwrap();
    let out = foresee(&["annotate", root, "--quiet"]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    let looked = dir.path().join("slam_offline").join("");
    assert!(err.contains(&format!("no map found under {}", looked.display())), "{err}");
    assert!(err.contains(&format!("foresee map build {root} --mapping <session>")), "{err}");
    assert!(!err.contains("<map name>") && !err.contains("<give --map>"), "{err}");
}
