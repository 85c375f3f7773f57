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
fn train_print_config_parses_back_and_names_optional_fields() {
    let dir = tempfile::tempdir().unwrap();
    let out = foresee().args(["train", "data", "--print-config", "--out"]).arg(dir.path()).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8(out.stdout).unwrap();
    let cfg = foresee_net::training::TrainConfig::from_toml(&text, std::path::Path::new("stdout")).unwrap();
    assert_eq!(cfg.sampler.session_frames, None);
    assert!(text.contains("# [sampler] session_frames = N"), "{text}");
    let with = text.replace("[sampler]\n", "[sampler]\nsession_frames = 150\n");
    let cfg = foresee_net::training::TrainConfig::from_toml(&with, std::path::Path::new("edited")).unwrap();
    assert_eq!(cfg.sampler.session_frames, Some(150), "{with}");
    assert!(text.contains("# [optim] ema_decay = D") && text.contains("warmup_steps = 0"), "{text}");
    let with = text.replace("[optim]\n", "[optim]\nema_decay = 0.99\n");
    let cfg = foresee_net::training::TrainConfig::from_toml(&with, std::path::Path::new("edited")).unwrap();
    assert_eq!(cfg.optim.ema_decay, Some(0.99), "{with}");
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
    let run_json = dir.path().join("runs/LinSOGM/run_000.json");
    let first = std::fs::read(&run_json).unwrap();
    let again = run();
    assert!(again.status.success());
    assert_eq!(std::fs::read(&run_json).unwrap(), first, "a finished run is reused as it is");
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
    // the same run as MCAP (default path under replays/), read back
    let out =
        foresee().args(["nav", "replay"]).arg(dir.path()).args(["--method", "LinSOGM", "--mcap"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let mcap_path = dir.path().join("replays/LinSOGM_run_000.mcap");
    let bytes = std::fs::read(&mcap_path).unwrap();
    let mut topics = std::collections::BTreeMap::<String, usize>::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        *topics.entry(m.unwrap().channel.topic.clone()).or_default() += 1;
    }
    let cycles = topics["/tf"];
    assert!(cycles > 10, "{topics:?}");
    assert_eq!((topics["/people"], topics["/plan/trajectory"]), (cycles, cycles), "{topics:?}");
    assert!(topics.get("/risk/dynamic").is_some_and(|&n| n > 0 && n <= cycles), "{topics:?}");
    let out = foresee().args(["nav", "experiment", "--methods", "teleport", "--out"]).arg(dir.path()).output().unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown method 'teleport'"));

    // another SRM is another experiment: the run is not reused
    let original = foresee()
        .args(["nav", "experiment", "--world", world, "--methods", "linsogm", "--runs", "1", "--density", "0.035"])
        .args(["--seed0", "11", "--quiet", "--srm", "original", "--out"])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(original.status.success(), "{}", String::from_utf8_lossy(&original.stderr));
    let rerun: serde_json::Value = serde_json::from_slice(&std::fs::read(&run_json).unwrap()).unwrap();
    let before: serde_json::Value = serde_json::from_slice(&first).unwrap();
    assert_ne!(rerun["fingerprint"], before["fingerprint"]);

    let bad = |args: &[&str]| {
        let out =
            foresee().args(["nav", "experiment", "--quiet", "--out"]).arg(dir.path()).args(args).output().unwrap();
        assert!(!out.status.success(), "{args:?} accepted");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let err = bad(&["--srm", "fuzzy"]);
    assert!(err.contains("'fuzzy'") && err.contains("--srm") && err.contains("paper, original"), "{err}");
    let cfg = dir.path().join("nav.toml");
    std::fs::write(&cfg, "[srm]\npower = 3.0\nwobble = 1\n").unwrap();
    let err = bad(&["--config", cfg.to_str().unwrap()]);
    assert!(err.contains("nav.toml") && err.contains("wobble"), "{err}");
    std::fs::write(&cfg, "[srm]\npower = -1.0\n").unwrap();
    let err = bad(&["--config", cfg.to_str().unwrap()]);
    assert!(err.contains("power"), "{err}");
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

#[test]
fn a_closed_pipe_ends_the_output_quietly() {
    use std::process::Stdio;
    // `foresee … | head` whose reader has gone: the read end is closed before the child starts,
    // so its first write fails, however the threads are scheduled
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    let out = foresee().args(["config", "show"]).stdout(Stdio::from(writer)).stderr(Stdio::piped()).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked") && !err.contains("Broken pipe"), "{err}");
    assert_eq!(out.status.code(), Some(141), "SIGPIPE's status, as a shell reports it");
}

#[test]
fn a_second_writer_is_refused_naming_the_first() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("data");
    let held = foresee_io::lock::WriterLock::acquire(&root, "foresee sim record (held by this test)").unwrap();
    let out = foresee()
        .args(["sim", "record", "--world", "atrium", "--duration", "1", "--out"])
        .arg(&root)
        .arg("--quiet")
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains(&format!("pid {}", std::process::id())) && err.contains("held by this test"), "{err}");
    assert!(!root.join("runs").exists() || std::fs::read_dir(root.join("runs")).unwrap().next().is_none());
    drop(held);
}

/// Records a 0.2 s mapping session (2 frames) into `root`; returns its name.
fn record_tiny(root: &std::path::Path) -> &'static str {
    let name = "2022-05-05_05-05-05";
    let out = foresee()
        .args(["sim", "record", "--world", "hall", "--kind", "mapping", "--duration", "0.2", "--quiet", "--name", name])
        .arg("--out")
        .arg(root)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    name
}

fn stderr_of(out: &std::process::Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn export_names_the_path_it_cannot_write_and_leaves_no_folder() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("data");
    let session = record_tiny(&root);
    // a file name the file system refuses, in a folder the export has to create
    let made = dir.path().join("made");
    let target = made.join(format!("{}.ply", "x".repeat(300)));
    let out = foresee().args(["export", "ply"]).arg(&root).arg(session).arg("--out").arg(&target).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = stderr_of(&out);
    assert!(err.contains(&*target.to_string_lossy()), "the path is named: {err}");
    assert_eq!(err.matches("(os error").count(), 1, "the cause is named once: {err}");
    assert!(!made.exists(), "a failed export leaves no folder behind");
    // a read-only folder (root may write anyway: then there is nothing to check)
    let ro = dir.path().join("ro");
    std::fs::create_dir(&ro).unwrap();
    let mut perm = std::fs::metadata(&ro).unwrap().permissions();
    perm.set_readonly(true);
    std::fs::set_permissions(&ro, perm.clone()).unwrap();
    if std::fs::write(ro.join("probe"), b"").is_err() {
        let out = foresee()
            .args(["export", "ply"])
            .arg(&root)
            .arg(session)
            .arg("--out")
            .arg(ro.join("s.ply"))
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1));
        let err = stderr_of(&out);
        assert!(err.contains(&*ro.join("s.ply").to_string_lossy()) && err.contains("ermission denied"), "{err}");
        assert_eq!(err.matches("(os error").count(), 1, "{err}");
    }
    #[allow(clippy::permissions_set_readonly_false)]
    perm.set_readonly(false);
    std::fs::set_permissions(&ro, perm).unwrap();
    // the export itself works
    let ok = dir.path().join("ok/s.ply");
    let out = foresee().args(["export", "ply"]).arg(&root).arg(session).arg("--out").arg(&ok).output().unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
    assert!(std::fs::read(&ok).unwrap().starts_with(b"ply\n"));
}

#[test]
fn failed_recordings_leave_no_folder_and_name_their_limit() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().join("new/data");
    let record = |args: &[&str]| {
        foresee().args(["sim", "record", "--quiet"]).args(args).arg("--out").arg(&out_dir).output().unwrap()
    };
    let out = record(&["--duration", "1e12"]);
    assert_eq!(out.status.code(), Some(1));
    let err = stderr_of(&out);
    assert!(err.contains("--duration") && err.contains("86400 s") && err.contains("PB on disk"), "{err}");
    assert!(!dir.path().join("new").exists(), "{err}");
    let out = record(&["--density", "5"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(!dir.path().join("new").exists(), "{}", stderr_of(&out));
    let out = record(&["--world", "random:x"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(!dir.path().join("new").exists(), "{}", stderr_of(&out));
    // an output that cannot be a folder: the cause once, with the path
    let file = dir.path().join("a file");
    std::fs::write(&file, b"").unwrap();
    let out = foresee().args(["sim", "record", "--quiet", "--out"]).arg(file.join("data")).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = stderr_of(&out);
    assert!(err.contains("a file/data"), "{err}");
    assert_eq!(err.matches("(os error").count(), 1, "{err}");
}

#[test]
fn dataset_stats_and_check_name_damaged_files() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("data");
    let session = record_tiny(&root);
    let out = foresee().args(["dataset", "check", "--quiet"]).arg(&root).output().unwrap();
    assert!(out.status.success(), "{}", stderr_of(&out));
    assert!(String::from_utf8_lossy(&out.stdout).contains("PLY files of 1 sessions parse"));
    let frames = root.join("runs").join(session).join("velodyne_frames");
    let mut names: Vec<_> = std::fs::read_dir(&frames).unwrap().map(|e| e.unwrap().path()).collect();
    names.sort();
    let bytes = std::fs::read(&names[0]).unwrap();
    std::fs::write(&names[0], &bytes[..bytes.len() - 100]).unwrap();
    let out = foresee().args(["dataset", "stats"]).arg(&root).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = stderr_of(&out);
    assert!(err.contains(&*names[0].to_string_lossy()) && err.contains("truncated"), "{err}");
    assert!(err.contains("1 of 6 PLY files") && err.contains("foresee dataset check"), "{err}");
    // a file whose size is right but whose text is not: only the full check finds it
    let pose = root.join("runs").join(session).join("loc_pose.ply");
    std::fs::write(&pose, "ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nend_header\nnope\n").unwrap();
    let out = foresee().args(["dataset", "check", "--quiet"]).arg(&root).output().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = stderr_of(&out);
    assert!(err.contains(&*names[0].to_string_lossy()) && err.contains("loc_pose.ply"), "{err}");
    assert!(err.contains("'nope'") && err.contains("2 of 6 PLY files"), "{err}");
}

#[test]
fn zero_counts_densities_and_spans_are_refused_before_any_work() {
    for args in [
        &["sim", "render", "root", "s", "--size", "0"][..],
        &["sim", "render", "root", "s", "--every", "0"],
        &["predict", "root", "s", "--checkpoint", "c", "--px-per-cell", "0"],
        &["eval", "sogm", "root", "--every", "0"],
        &["export", "ply", "root", "s", "--every", "0"],
    ] {
        let out = foresee().args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(2), "{args:?} accepted");
        let err = stderr_of(&out);
        assert!(err.contains("must be at least 1"), "{args:?}: {err}");
    }
    let out = foresee().args(["nav", "experiment", "--density", "5", "--out", "nowhere"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(stderr_of(&out).contains("must be in [0, 2] people per m²"), "{}", stderr_of(&out));
    for args in [
        &["predict", "root", "s", "--checkpoint", "c", "--from", "10", "--to", "2"][..],
        &["export", "ply", "root", "s", "--from", "10", "--to", "2"],
    ] {
        let out = foresee().args(args).output().unwrap();
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        assert!(stderr_of(&out).contains("--from 10 is after --to 2"), "{args:?}: {}", stderr_of(&out));
    }
}

/// `export mcap` with the shipped network: every topic, the prediction count that
/// `--sogm-every` gives, and a file the `mcap` reader accepts (`foresee_export`'s tests check
/// the messages' numbers).
#[test]
fn export_mcap_writes_every_topic_with_the_shipped_network() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("data");
    let name = "2022-06-06_06-06-06";
    let rec = foresee()
        .args(["sim", "record", "--world", "atrium", "--kind", "crowd", "--duration", "0.6", "--quiet", "--name", name])
        .arg("--out")
        .arg(&root)
        .output()
        .unwrap();
    assert!(rec.status.success(), "{}", stderr_of(&rec));
    let weights = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/cpu");
    let out = dir.path().join("s.mcap");
    let run = foresee()
        .args(["export", "mcap"])
        .arg(&root)
        .arg(name)
        .args(["--sogm-every", "2", "--quiet", "--checkpoint"])
        .arg(&weights)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", stderr_of(&run));
    let text = String::from_utf8_lossy(&run.stdout);
    assert!(text.contains("6 frames"), "{text}");
    // frames 0, 2, 4 are chosen; the network needs three, so 2 and 4 are predicted
    for (topic, n) in [("/tf", 7), ("/lidar/points", 6), ("/people", 6), ("/sogm/dynamic", 2)] {
        let line = text.lines().find(|l| l.trim_start().starts_with(topic)).unwrap_or_else(|| panic!("{text}"));
        assert!(line.trim_end().ends_with(&format!("{n} messages")), "{line}");
    }
    let bytes = std::fs::read(&out).unwrap();
    assert_eq!(mcap::MessageStream::new(&bytes).unwrap().count(), 7 + 6 + 6 + 2);
}
