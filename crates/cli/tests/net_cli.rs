//! `foresee net|train|eval sogm|predict` end to end on tiny simulated sessions with ideal
//! annotations: training, exact resumption, evaluation against the baselines, prediction
//! outputs, and clear errors on bad input.
#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::{Command, Output};

fn foresee() -> Command {
    Command::new(env!("CARGO_BIN_EXE_foresee"))
}

fn run(args: &[&str]) -> Output {
    foresee().args(args).output().unwrap()
}

fn ok(args: &[&str]) -> String {
    let out = run(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "foresee {args:?} failed:\n{err}");
    String::from_utf8(out.stdout).unwrap()
}

fn fails(args: &[&str], needles: &[&str]) {
    let out = run(args);
    assert_eq!(out.status.code(), Some(1), "foresee {args:?} should fail");
    let err = String::from_utf8_lossy(&out.stderr);
    for n in needles {
        assert!(err.contains(n), "foresee {args:?}: error should mention `{n}`:\n{err}");
    }
}

fn record(root: &Path, seed: &str) {
    ok(&["sim", "record", "--duration", "3", "--seed", seed, "--quiet", "--out", root.to_str().unwrap()]);
}

/// (step, loss) rows of a log.csv.
fn losses(dir: &Path) -> Vec<(u64, f64)> {
    let text = std::fs::read_to_string(dir.join("log.csv")).unwrap();
    text.lines()
        .skip(1)
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            (v[1].parse().unwrap(), v[2].parse().unwrap())
        })
        .collect()
}

const TINY: &str = "steps_per_epoch = 3\nbatch_points = 6000\nval_frames = 3\n\
[data]\nradius_m = 4.0\nreference_dynamic_selection = false\n";

/// The training commands of `models/cpu/reproduce.sh`, with their flags as the script gives
/// them, resolve the shipped configs (a `--preset` beside a config with a `[net]` section is
/// refused, and the script once had both).
#[test]
fn the_shipped_training_commands_resolve_their_configs() {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let here = repo.join("models/cpu");
    let script = std::fs::read_to_string(here.join("reproduce.sh")).unwrap();
    let lines: Vec<&str> = script.lines().filter(|l| l.contains("train \"$root\"")).collect();
    assert_eq!(lines.len(), 2, "two training runs");
    let dir = tempfile::tempdir().unwrap();
    for line in lines {
        let name = line.split("--config \"$here/").nth(1).and_then(|r| r.split('"').next()).expect("--config");
        let mut args = vec!["train".to_string(), dir.path().display().to_string()];
        if let Some(rest) = line.split("--preset ").nth(1) {
            args.extend(["--preset".into(), rest.split_whitespace().next().unwrap().to_string()]);
        }
        let cfg = here.join(name);
        args.extend([
            "--config".into(),
            cfg.display().to_string(),
            "--out".into(),
            dir.path().join("t").display().to_string(),
        ]);
        args.push("--print-config".into());
        let refs: Vec<&str> = args.iter().map(String::as_str).collect();
        let printed = ok(&refs);
        assert!(printed.contains("preset = \"cpu\"") && printed.contains("steps_per_epoch = 500"), "{name}: {printed}");
    }
}

#[test]
fn net_info_lists_layers() {
    let text = ok(&["net", "info", "--preset", "tiny"]);
    assert!(text.contains("20734") || text.contains("20,734"), "{text}");
    let json: serde_json::Value = serde_json::from_str(&ok(&["net", "info", "--preset", "tiny", "--json"])).unwrap();
    assert_eq!(json["total"], 20_734);
    fails(&["net", "info", "--preset", "huge"], &["huge"]);
}

#[test]
fn train_resume_eval_predict() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path().join("data");
    let r = root.to_str().unwrap();
    record(&root, "1");
    record(&root, "2");
    let sessions: Vec<String> = {
        let mut v: Vec<String> = std::fs::read_dir(root.join("runs"))
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        v.sort();
        v
    };
    let (train_s, val_s) = (&sessions[0], &sessions[1]);
    let cfg = dir.path().join("tiny.toml");
    std::fs::write(&cfg, TINY).unwrap();
    let c = cfg.to_str().unwrap();
    let out_a = dir.path().join("a");
    let a = out_a.to_str().unwrap();

    // no annotations yet: none to pick, or the picked one has none
    fails(&["train", r, "--preset", "tiny", "--config", c, "--out", a, "--quiet"], &["no annotated session", r]);
    let pick = ["train", r, "--preset", "tiny", "--config", c, "--out", a, "--quiet", "--sessions", train_s.as_str()];
    fails(&pick, &["no annotated frames", train_s]);
    fails(&["eval", "sogm", r], &["no annotated session", r]);
    ok(&["net", "ideal-labels", r]);
    // a 3 s session has no frame with 4 s of following frames (cpu preset horizon)
    fails(&["eval", "sogm", r, "--preset", "cpu"], &["4.0 s"]);
    fails(&["train", r, "--out", a, "--quiet"], &["4.0 s", "following frames"]);
    // unknown config field
    let bad = dir.path().join("bad.toml");
    std::fs::write(&bad, "epochs = 1\nbatchpoints = 3\n").unwrap();
    fails(&["train", r, "--config", bad.to_str().unwrap(), "--out", a], &["unknown field", "batchpoints"]);
    let gpu = dir.path().join("gpu");
    // a GPU in a build without the `cuda` feature (the default build): a clear error up front
    // (the binary and this test share one foresee-net, so they agree on the feature)
    if !foresee_net::ComputeDevice::CUDA_BUILT {
        fails(
            &["train", r, "--preset", "tiny", "--config", c, "--out", gpu.to_str().unwrap(), "--device", "cuda:1"],
            &["cuda:1", "foresee-net/cuda"],
        );
        assert!(!gpu.exists(), "a refused device writes nothing");
    }
    let o = run(&["train", r, "--out", a, "--device", "tpu"]);
    assert_eq!(o.status.code(), Some(2), "a bad --device is a usage error");
    assert!(String::from_utf8_lossy(&o.stderr).contains("cuda:N"));

    // a session without annotations (e.g. a mapping session) is left out of the default selection
    record(&root, "3");
    assert_eq!(std::fs::read_dir(root.join("runs")).unwrap().count(), 3, "a third session");
    // every annotated session held out for validation: nothing to train on, and it says why
    let both = format!("{val_s},{train_s}");
    fails(
        &["train", r, "--preset", "tiny", "--config", c, "--val-sessions", &both, "--out", a, "--quiet"],
        &["every annotated session is a validation session", "--val-sessions"],
    );
    // uninterrupted: 2 epochs × 3 steps
    let common = ["--preset", "tiny", "--config", c, "--val-sessions", val_s.as_str(), "--quiet"];
    let mut args = vec!["train", r, "--out", a, "--epochs", "2"];
    args.extend(common);
    ok(&args);
    for f in [
        "model.bpk",
        "model.json",
        "optimizer.bpk",
        "train_state.json",
        "train_config.toml",
        "log.csv",
        "val.csv",
        "curves.png",
    ] {
        assert!(out_a.join(f).exists(), "{f}");
    }
    let full = losses(&out_a);
    assert_eq!(full.len(), 6);
    assert!(full.iter().all(|(_, l)| l.is_finite() && *l > 0.0));

    // 1 epoch, then resume to 2: the same loss curve
    let out_b = dir.path().join("b");
    let b = out_b.to_str().unwrap();
    let mut args = vec!["train", r, "--out", b, "--epochs", "1"];
    args.extend(common);
    ok(&args);
    assert_eq!(losses(&out_b).len(), 3);
    // without --quiet and with stderr a pipe (not a terminal): the bar becomes plain progress
    // lines and the lines printed above it reach stderr as plain text
    let mut args = vec!["train", r, "--out", b, "--epochs", "2", "--resume"];
    args.extend(&common[..common.len() - 1]);
    let o = run(&args);
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    for needle in ["starting at step 3", "epoch 1: validation AP Total", "usable frames", "steps ("] {
        assert!(err.contains(needle), "stderr should have `{needle}`:\n{err}");
    }
    let resumed = losses(&out_b);
    assert_eq!(resumed.len(), 6);
    for ((sa, la), (sb, lb)) in full.iter().zip(&resumed) {
        assert_eq!(sa, sb);
        assert!((la - lb).abs() <= 1e-4 * la.abs().max(1.0), "step {sa}: {la} vs resumed {lb}");
    }
    // a finished checkpoint is not overwritten by a fresh run without --force
    let mut args = vec!["train", r, "--out", b, "--epochs", "2"];
    args.extend(common);
    fails(&args, &["--resume", "--force", "train_state.json"]);
    // a checkpoint with flipped bytes (same size) is refused on load, naming the file
    let out_c = dir.path().join("c");
    std::fs::create_dir_all(&out_c).unwrap();
    for e in std::fs::read_dir(&out_b).unwrap() {
        let e = e.unwrap();
        if e.file_type().unwrap().is_file() {
            std::fs::copy(e.path(), out_c.join(e.file_name())).unwrap();
        }
    }
    let mut w = std::fs::read(out_c.join("model.bpk")).unwrap();
    let mid = w.len() / 2;
    for x in &mut w[mid..mid + 64] {
        *x ^= 0x5a;
    }
    std::fs::write(out_c.join("model.bpk"), &w).unwrap();
    let c_out = out_c.to_str().unwrap();
    fails(&["eval", "sogm", r, "--checkpoint", c_out, "--sessions", val_s], &["model.bpk", "corrupted"]);
    let mut args = vec!["train", r, "--out", c_out, "--epochs", "3", "--resume"];
    args.extend(common);
    fails(&args, &["model.bpk", "corrupted"]);
    // warm-up and a weight average: the log's rate ramps up, the model is the average (not
    // the trained weights, kept beside it), and a resumed run follows the same curve
    let steady = dir.path().join("steady.toml");
    std::fs::write(&steady, format!("{TINY}[optim]\nwarmup_steps = 4\nema_decay = 0.9\n")).unwrap();
    let s = steady.to_str().unwrap();
    let (out_e, out_f) = (dir.path().join("e"), dir.path().join("f"));
    let (e, f) = (out_e.to_str().unwrap(), out_f.to_str().unwrap());
    let ema_common = ["--preset", "tiny", "--config", s, "--val-sessions", val_s.as_str(), "--quiet"];
    let mut args = vec!["train", r, "--out", e, "--epochs", "2"];
    args.extend(ema_common);
    ok(&args);
    let log = std::fs::read_to_string(out_e.join("log.csv")).unwrap();
    let lrs: Vec<f64> = log.lines().skip(1).map(|l| l.split(',').nth(6).unwrap().parse().unwrap()).collect();
    assert_eq!(lrs.len(), 6);
    // epochs 0 and 1 both run at the base rate (ref §4.2)
    for (k, want) in [0.0025, 0.005, 0.0075, 0.01, 0.01, 0.01].iter().enumerate() {
        assert!((lrs[k] - want).abs() < 1e-12, "step {k}: lr {} vs {want}", lrs[k]);
    }
    let bytes = |p: &Path| std::fs::read(p).unwrap();
    assert_ne!(bytes(&out_e.join("model.bpk")), bytes(&out_e.join("model_train.bpk")));
    let mut args = vec!["train", r, "--out", f, "--epochs", "1"];
    args.extend(ema_common);
    ok(&args);
    let mut args = vec!["train", r, "--out", f, "--epochs", "2", "--resume"];
    args.extend(ema_common);
    ok(&args);
    for ((sa, la), (sb, lb)) in losses(&out_e).iter().zip(&losses(&out_f)) {
        assert_eq!(sa, sb);
        assert!((la - lb).abs() <= 1e-4 * la.abs().max(1.0), "step {sa}: {la} vs resumed {lb}");
    }
    // the averaged network is a usable checkpoint, and a resumed one scores as the uninterrupted
    let score = |ck: &str| {
        let json = ok(&["eval", "sogm", r, "--checkpoint", ck, "--sessions", val_s, "--every", "8", "--json"]);
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        v["summary"][0]["standard"]["total"].as_f64().unwrap()
    };
    let (se, sf) = (score(e), score(f));
    assert!(se.is_finite() && (se - sf).abs() < 1e-3, "{se} vs resumed {sf}");
    // and so does the plain resumed run (the batch-norm statistics are saved merged)
    let (sa, sb) = (score(a), score(b));
    assert!(sa.is_finite() && (sa - sb).abs() < 1e-3, "{sa} vs resumed {sb}");
    let bad = dir.path().join("bad_ema.toml");
    std::fs::write(&bad, format!("{TINY}[optim]\nema_decay = 1.0\n")).unwrap();
    let mut args = vec!["train", r, "--out", f, "--epochs", "1", "--config", bad.to_str().unwrap()];
    args.extend(&ema_common[..2]);
    fails(&args, &["optim.ema_decay", "not in (0, 1)"]);

    // a checkpoint of another preset
    fails(&["train", r, "--out", b, "--epochs", "3", "--resume", "--preset", "cpu", "--quiet"], &["`tiny`", "`cpu`"]);
    fails(&["eval", "sogm", r, "--checkpoint", a, "--preset", "cpu"], &["`tiny`", "`cpu`"]);

    // a new run from a trained network's weights: same first batch, a lower first loss than
    // from the initial weights; where the weights came from is recorded; a resumed run and
    // another preset are refused
    let out_g = dir.path().join("g");
    let g = out_g.to_str().unwrap();
    let mut args = vec!["train", r, "--out", g, "--epochs", "1", "--init", a];
    args.extend(common);
    ok(&args);
    let (fresh, tuned) = (full[0].1, losses(&out_g)[0].1);
    assert!(tuned < 0.9 * fresh, "first loss from the trained weights {tuned} vs from the initial ones {fresh}");
    let init: serde_json::Value = serde_json::from_slice(&std::fs::read(out_g.join("init.json")).unwrap()).unwrap();
    assert_eq!(init["init"], a);
    assert_eq!(init["weights_sha256"].as_str().unwrap().len(), 64);
    let o = run(&["train", r, "--out", g, "--epochs", "2", "--init", a, "--resume"]);
    assert_eq!(o.status.code(), Some(2), "--init with --resume is a usage error");
    fails(&["train", r, "--out", &format!("{g}2"), "--init", a, "--preset", "cpu", "--quiet"], &["`tiny`", "`cpu`"]);
    fails(&["train", r, "--out", &format!("{g}3"), "--init", r, "--preset", "tiny", "--config", c], &["model.json"]);

    // evaluation with the baselines
    let json = ok(&["eval", "sogm", r, "--checkpoint", a, "--sessions", val_s, "--every", "4", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let names: Vec<&str> = v["summary"].as_array().unwrap().iter().map(|m| m["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["SOGM-net", "Static", "LinSOGM", "GtSOGM"]);
    assert_eq!(v["report"]["times_s"].as_array().unwrap().len(), 4);
    let table = ok(&["eval", "sogm", r, "--checkpoint", a, "--sessions", val_s, "--every", "8"]);
    assert!(table.contains("GtSOGM") && table.contains("Total"), "{table}");

    // per-step thresholds for DeepSOGM_cal: only with a network; written beside it
    fails(&["eval", "sogm", r, "--sessions", val_s, "--calibrate"], &["--calibrate needs --checkpoint"]);
    // the default selection is the annotated sessions (the third one has no annotations)
    let json = ok(&["eval", "sogm", r, "--checkpoint", a, "--every", "8", "--json"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert!(v["report"]["frames"].as_u64().unwrap() > 0, "{v}");
    let json =
        ok(&["eval", "sogm", r, "--checkpoint", a, "--sessions", val_s, "--every", "4", "--json", "--calibrate"]);
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let file: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out_a.join("calibration.json")).unwrap()).unwrap();
    // the same calibration on stdout and in the file (f32 values printed as f64 on stdout)
    assert_eq!(v["calibration"]["calibration"]["score"], file["score"]);
    assert_eq!(file["beta"], 1.0);
    let thresholds = file["thresholds"].as_array().unwrap();
    for (a, b) in thresholds.iter().zip(v["calibration"]["calibration"]["thresholds"].as_array().unwrap()) {
        assert!((a.as_f64().unwrap() - b.as_f64().unwrap()).abs() < 1e-6, "{a} {b}");
    }
    assert_eq!(thresholds.len(), 4, "one per step");
    assert!(thresholds.iter().all(|t| (0.0..=1.0).contains(&t.as_f64().unwrap())), "{file}");
    assert_eq!(file["sessions"][0], val_s.as_str());
    let table = ok(&["eval", "sogm", r, "--checkpoint", a, "--sessions", val_s, "--every", "8", "--calibrate"]);
    assert!(table.contains("| t (s) | τ* | gain |") && table.contains("calibration.json"), "{table}");
    // elsewhere, with F0.5, and without the steps of low score
    let strict = dir.path().join("strict.json");
    let s = strict.to_str().unwrap();
    let cal = ["eval", "sogm", r, "--checkpoint", a, "--sessions", val_s, "--every", "8", "--calibrate"];
    let strict_args = ["--calibrate-beta", "0.5", "--calibrate-min-score", "0.99", "--calibration-out", s, "--quiet"];
    ok(&[&cal[..], &strict_args].concat());
    let file: serde_json::Value = serde_json::from_slice(&std::fs::read(&strict).unwrap()).unwrap();
    assert_eq!((file["min_score"].as_f64(), file["beta"].as_f64()), (Some(0.99), Some(0.5)));
    fails(&[&cal[..], &["--calibrate-min-score", "2", "--calibration-out", s]].concat(), &["min_score"]);
    fails(&[&cal[..], &["--calibrate-beta", "0", "--calibration-out", s]].concat(), &["beta"]);

    // prediction: npy, png, gif
    let pred = dir.path().join("pred");
    ok(&["predict", r, val_s, "--checkpoint", a, "--out", pred.to_str().unwrap(), "--quiet"]);
    let npys = std::fs::read_dir(pred.join("sogm")).unwrap().count();
    assert_eq!(npys, 28, "frames 2..30");
    assert!(pred.join("sogm.gif").exists());
    let first = std::fs::read_dir(pred.join("sogm")).unwrap().next().unwrap().unwrap().path();
    let bytes = std::fs::read(&first).unwrap();
    assert_eq!(&bytes[..6], b"\x93NUMPY");
    let header = String::from_utf8_lossy(&bytes[10..128]);
    assert!(header.contains("'<f4'") && header.contains("(5, 3, 16, 16)"), "{header}");
    let stem = first.file_stem().unwrap().to_str().unwrap().to_string();
    assert!(pred.join("png").join(format!("{stem}.png")).exists());
    let one = dir.path().join("one");
    ok(&["predict", r, val_s, "--checkpoint", a, "--frame", &stem, "--out", one.to_str().unwrap(), "--quiet"]);
    assert_eq!(std::fs::read_dir(one.join("labels")).unwrap().count(), 1);
    fails(
        &["predict", r, val_s, "--checkpoint", a, "--frame", "1.000000", "--out", one.to_str().unwrap()],
        &["no such frame"],
    );
}
