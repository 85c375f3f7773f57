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
    for cmd in ["demo", "dataset", "config", "sim"] {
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

#[test]
fn sim_record_stats_and_render() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("data");
    let out = foresee()
        .args([
            "sim",
            "record",
            "--world",
            "hall",
            "--seed",
            "4",
            "--duration",
            "0.5",
            "--quiet",
            "--name",
            "2022-03-08_12-34-12",
            "--out",
        ])
        .arg(&root)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(String::from_utf8_lossy(&out.stdout).contains("recorded 2022-03-08_12-34-12"));
    let out = foresee().args(["dataset", "stats", "--json"]).arg(&root).output().unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["sessions"][0]["frames"], 5);
    assert_eq!(v["sessions"][0]["labels"], "ground_truth");
    assert_eq!(v["sessions"][0]["date"], "2022-03-08 12:34:12");
    let tum = dir.path().join("gt.txt");
    let out = foresee()
        .args(["dataset", "tum"])
        .arg(&root)
        .args(["2022-03-08_12-34-12", "--gt", "--out"])
        .arg(&tum)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&tum).unwrap();
    assert_eq!(text.lines().filter(|l| !l.starts_with('#')).count(), 5);
    assert!(text.lines().nth(1).unwrap().starts_with("1646742852.000000000 "), "{text}");
    let png = dir.path().join("top.png");
    let out = foresee()
        .args(["sim", "render"])
        .arg(&root)
        .args(["2022-03-08_12-34-12", "--at", "0.2", "--out"])
        .arg(&png)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(std::fs::read(&png).unwrap().starts_with(b"\x89PNG"));
    let gif = dir.path().join("top.gif");
    let out = foresee()
        .args(["sim", "render"])
        .arg(&root)
        .args(["2022-03-08_12-34-12", "--until", "0.4", "--every", "1", "--quiet", "--out"])
        .arg(&gif)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(std::fs::read(&gif).unwrap().starts_with(b"GIF89a"));
    let out =
        foresee().args(["sim", "render"]).arg(&root).args(["2022-03-08_12-34-12", "--at", "50"]).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no frame between"));
}

#[test]
fn sim_record_rejects_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let out = foresee().args(["sim", "record", "--duration", "-3", "--out"]).arg(dir.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("duration"), "{}", String::from_utf8_lossy(&out.stderr));
    let out = foresee().args(["sim", "record", "--world", "nowhere", "--out"]).arg(dir.path()).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("no built-in world 'nowhere'"));
    let bad = dir.path().join("w.toml");
    std::fs::write(&bad, "name = 3\n").unwrap();
    let out = foresee().args(["sim", "record", "--world"]).arg(&bad).arg("--out").arg(dir.path()).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("w.toml"), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn demo_quick_runs_and_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let run = || foresee().args(["demo", "--quick", "--quiet", "--out"]).arg(dir.path()).output().unwrap();
    let first = run();
    assert!(first.status.success(), "{}", String::from_utf8_lossy(&first.stderr));
    let text = String::from_utf8_lossy(&first.stdout).into_owned();
    assert!(text.contains("(recorded)"), "{text}");
    assert!(dir.path().join("report/dataset.txt").exists());
    let second = run();
    assert!(second.status.success());
    let text = String::from_utf8_lossy(&second.stdout).into_owned();
    assert!(text.contains("exists, skipped") && !text.contains("(recorded)"), "a second run resumes:\n{text}");
    // the quick demo trains the network and evaluates it against the baselines
    let sogm = std::fs::read_to_string(dir.path().join("sogm/summary.md")).unwrap();
    for m in ["SOGM-net", "Static", "LinSOGM", "GtSOGM"] {
        assert!(sogm.contains(m), "{m} missing:\n{sogm}");
    }
    assert!(dir.path().join("train/model.bpk").exists());
    assert!(std::fs::read(dir.path().join("sogm/prediction.gif")).unwrap().starts_with(b"GIF89a"));

    // the annotated validation session (the newest) as a PLY for 3D viewers, with the SOGM
    let mut runs: Vec<String> = std::fs::read_dir(dir.path().join("data/runs"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    runs.sort();
    let ply = dir.path().join("export.ply");
    let out = foresee()
        .args(["export", "ply"])
        .arg(dir.path().join("data"))
        .arg(runs.last().unwrap())
        .args(["--every", "20", "--sogm-threshold", "0.0", "--checkpoint"])
        .arg(dir.path().join("train"))
        .arg("--out")
        .arg(&ply)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(text.contains("coloured by label") && text.contains("SOGM cells"), "{text}");
    let bytes = std::fs::read(&ply).unwrap();
    let head = String::from_utf8_lossy(&bytes[..bytes.len().min(600)]).into_owned();
    let vertices: usize =
        head.split("element vertex ").nth(1).unwrap().split_whitespace().next().unwrap().parse().unwrap();
    let edges: usize = head.split("element edge ").nth(1).unwrap().split_whitespace().next().unwrap().parse().unwrap();
    let body = bytes.len() - head.find("end_header\n").unwrap() - "end_header\n".len();
    assert_eq!(body, vertices * 15 + edges * 8, "{head}");
    // every cell of every step is drawn at threshold 0: 40 × 95 × 95 SOGM points at least
    assert!(vertices > 40 * 95 * 95 && edges > 10, "{vertices} vertices, {edges} edges");

    // DeepSOGM in the closed loop with that network: it needs --checkpoint, then runs
    let nav = dir.path().join("nav_deep");
    let world = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/small_room.toml");
    let args = ["nav", "experiment", "--world", world, "--methods", "deepsogm", "--runs", "1", "--density", "0.035"];
    let out = foresee().args(args).args(["--quiet", "--out"]).arg(&nav).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--checkpoint"), "{}", String::from_utf8_lossy(&out.stderr));
    let out = foresee()
        .args(args)
        .args(["--seed0", "11", "--quiet", "--checkpoint"])
        .arg(dir.path().join("train"))
        .arg("--out")
        .arg(&nav)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&std::fs::read(nav.join("results.json")).unwrap()).unwrap();
    assert_eq!(v["runs"][0]["method"], "DeepSOGM", "{v}");
    assert!(v["runs"][0]["metrics"]["time_to_finish_s"].as_f64().is_some(), "{v}");
}

#[test]
fn nav_experiment_small_world_resumes_and_replays() {
    let dir = tempfile::tempdir().unwrap();
    let world = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/small_room.toml");
    let run = || {
        foresee()
            .args(["nav", "experiment", "--world", world, "--methods", "linsogm", "--runs", "1", "--density", "0.035"])
            .args(["--seed0", "11", "--traces", "--quiet", "--out"])
            .arg(dir.path())
            .output()
            .unwrap()
    };
    let out = run();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(text.contains("LinSOGM"), "{text}");
    for f in ["summary.md", "runs.csv", "summary.csv", "results.json"] {
        assert!(dir.path().join(f).exists(), "{f} missing");
    }
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("results.json")).unwrap()).unwrap();
    assert_eq!(v["runs"][0]["metrics"]["reached_goal"], true, "{v}");
    let again = run();
    assert!(again.status.success());
    let gif = dir.path().join("r.gif");
    let out = foresee()
        .args(["nav", "replay"])
        .arg(dir.path())
        .args(["--method", "LinSOGM", "--out"])
        .arg(&gif)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(std::fs::read(&gif).unwrap().starts_with(b"GIF89a"));
    let out = foresee().args(["nav", "experiment", "--methods", "teleport", "--out"]).arg(dir.path()).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown method 'teleport'"));
}

#[test]
fn nav_encounters_on_a_simulated_session() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("data");
    let out = foresee()
        .args(["sim", "record", "--seed", "5", "--duration", "1", "--quiet", "--name", "2022-01-01_00-00-00", "--out"])
        .arg(&root)
        .output()
        .unwrap();
    assert!(out.status.success());
    let out = foresee().args(["nav", "encounters", "--json"]).arg(&root).arg("2022-01-01_00-00-00").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["frames"], 10);
    assert_eq!(v["labels"], "ground truth");
}
