//! `foresee experiment lifelong --quick` end to end on two rows of one world: the data is
//! recorded, mapped and annotated, each row trains and is evaluated, the table is written
//! under the budget's name, a rerun reuses the rows, another evaluation stride re-evaluates
//! without retraining or on a world it lacks, another budget trains afresh, and rows trained
//! side by side (`--jobs 2`) are the same as one by one; cut sessions and other seeds get
//! folders of their own, and several seeds give a mean ± std table of the seeds' scores.
#![allow(clippy::unwrap_used)]

use std::path::Path;
use std::process::{Command, Output};

fn lifelong(out: &Path, rows: &str, extra: &[&str]) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_foresee"));
    c.args(["experiment", "lifelong", "--quick", "--quiet", "--rows", rows, "--out"]).arg(out).args(extra);
    let o = c.output().unwrap();
    assert!(o.status.success(), "{}\n{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr));
    o
}

#[test]
fn lifelong_quick_two_rows_resume_and_budget() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("ll");
    let o = lifelong(&out, "A1,a12", &[]);
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    // Only the Atrium source is needed by A1 and A12.
    assert!(out.join("data_A").is_dir() && !out.join("data_H").exists() && !out.join("data_S").exists(), "{text}");
    let md = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert_eq!(md, std::fs::read_to_string(out.join("table_1x2.md")).unwrap());
    let row = |md: &str, name: &str| -> Vec<f64> {
        let line = md.lines().find(|l| l.starts_with(&format!("| {name} |"))).unwrap_or_else(|| panic!("{name}: {md}"));
        line.split('|').skip(3).filter_map(|c| c.trim().parse().ok()).collect()
    };
    for name in ["A1", "A12", "*LinSOGM*", "*GtSOGM*"] {
        let v = row(&md, name);
        assert_eq!(v.len(), 4, "{name}: one world, four numbers: {md}");
        assert!(v.iter().all(|x| (0.0..=100.0).contains(x)), "{name}: {v:?}");
    }
    assert!(row(&md, "*GtSOGM*")[3] > 20.0, "the ground truth is the ceiling: {md}");
    assert!(!md.contains("| A123 |") && !md.contains("A+H"), "{md}");
    assert!(out.join("runs/1x2/00_A1/lifelong.json").is_file() && out.join("runs/1x2/01_A12/model.bpk").is_file());

    // A rerun reuses both rows and writes the same table.
    let o = lifelong(&out, "A1,a12", &[]);
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(text.contains("  A1: exists, skipped") && text.contains("  A12: exists, skipped"), "{text}");
    assert_eq!(std::fs::read_to_string(out.join("table.md")).unwrap(), md);

    // Another budget trains into its own folder and keeps the first table.
    let o = lifelong(&out, "A1", &["--steps-per-epoch", "3"]);
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(text.contains("  A1 (1 sessions)") && !text.contains("A1: exists"), "{text}");
    assert!(out.join("runs/1x3/00_A1/lifelong.json").is_file());
    assert_eq!(std::fs::read_to_string(out.join("table_1x2.md")).unwrap(), md);
    assert!(std::fs::read_to_string(out.join("table.md")).unwrap().contains("1 × 3 steps"));

    // A longer budget continues from the shorter one's row: its first steps are the same.
    let o = lifelong(&out, "A1", &["--epochs", "2", "--steps-per-epoch", "3", "--continue-from", "1x3"]);
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(text.contains("  A1: continues from"), "{text}");
    let log = |b: &str| std::fs::read_to_string(out.join(format!("runs/{b}/00_A1/log.csv"))).unwrap();
    let (short, long) = (log("1x3"), log("2x3"));
    assert_eq!(long.lines().count(), 1 + 6, "{long}");
    assert!(long.starts_with(&short), "the first 3 steps are the shorter run's:\n{short}\n{long}");
    assert!(out.join("runs/2x3/00_A1/lifelong.json").is_file() && !out.join("runs/2x3/00_A1.partial").exists());
    for (flag, needle) in [("1x2", "steps per epoch"), ("3x3", "at most 2 epochs"), ("13", "EPOCHSxSTEPS")] {
        let o = Command::new(env!("CARGO_BIN_EXE_foresee"))
            .args(["experiment", "lifelong", "--quick", "--quiet", "--rows", "A1", "--epochs", "2"])
            .args(["--steps-per-epoch", "3", "--continue-from", flag, "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success() && err.contains(needle), "{flag}: {err}");
    }

    // Another evaluation stride re-evaluates the trained row without training it again.
    let o = lifelong(&out, "A1", &["--eval-every", "7"]);
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(text.contains("  A1: evaluated every 20 frames before, re-evaluating"), "{text}");
    assert!(text.contains("00_A1 exists (1 epochs), skipped"), "{text}");
    let json = std::fs::read_to_string(out.join("runs/1x2/00_A1/lifelong.json")).unwrap();
    assert!(json.contains("\"eval_every\": 7"), "{json}");

    // A row evaluated on fewer worlds than this run validates on is evaluated again, on all.
    let o = lifelong(&out, "A1,A+H", &["--eval-every", "7"]);
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(text.contains("  A1: not evaluated on Hall before, re-evaluating"), "{text}");
    assert!(text.contains("00_A1 exists (1 epochs), skipped"), "{text}");
    let md = std::fs::read_to_string(out.join("table.md")).unwrap();
    for name in ["A1", "A+H", "*LinSOGM*"] {
        assert_eq!(row(&md, name).len(), 8, "{name}: two worlds, eight numbers: {md}");
    }
    // Once the Hall's data is there, every table is evaluated on it too, whatever the rows.
    let o = lifelong(&out, "A12", &["--eval-every", "7"]);
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(text.contains("  A12: evaluated every 20 frames before, re-evaluating"), "{text}");
    assert_eq!(row(&std::fs::read_to_string(out.join("table.md")).unwrap(), "A12").len(), 8);

    // Two rows trained side by side give the same networks as one after the other.
    let o = lifelong(&out, "A1,A12", &["--steps-per-epoch", "4", "--jobs", "2"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("2 at a time"));
    std::fs::rename(out.join("runs/1x4"), out.join("runs/1x4_side_by_side")).unwrap();
    lifelong(&out, "A1,A12", &["--steps-per-epoch", "4"]);
    // (model.bpk holds burn's random parameter ids, so the losses, the validation and the
    // scores are compared; the log's last column is the step's wall time.)
    for r in ["00_A1", "01_A12"] {
        let read = |b: &str, f: &str| std::fs::read_to_string(out.join(format!("runs/{b}/{r}/{f}"))).unwrap();
        for f in ["lifelong.json", "val.csv"] {
            assert_eq!(read("1x4", f), read("1x4_side_by_side", f), "{r}/{f}");
        }
        let losses = |b: &str| -> Vec<String> {
            read(b, "log.csv").lines().map(|l| l.rsplit_once(',').unwrap().0.to_string()).collect()
        };
        assert_eq!(losses("1x4").len(), 1 + 4);
        assert_eq!(losses("1x4"), losses("1x4_side_by_side"), "{r}");
    }

    // Cut sessions: only the first 3 usable frames of each training session are sampled, in
    // folders and tables of their own. The sampler state holds one potential per frame.
    let o = lifelong(&out, "A1,A12", &["--session-frames", "3", "--jobs", "2"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("on the first 3 usable frames of each session"));
    for (r, n) in [("00_A1", 3), ("01_A12", 6)] {
        let state = std::fs::read_to_string(out.join(format!("runs/1x2_f3/{r}/train_state.json"))).unwrap();
        let state: serde_json::Value = serde_json::from_str(&state).unwrap();
        let pots = state["sampler"]["potentials"].as_array().unwrap();
        let frames: usize = pots.iter().flat_map(|p| p.as_array().unwrap()).map(|c| c.as_array().unwrap().len()).sum();
        assert_eq!(frames, n, "{r}: {state}");
        let cfg = std::fs::read_to_string(out.join(format!("runs/1x2_f3/{r}/train_config.toml"))).unwrap();
        assert!(cfg.contains("session_frames = 3"), "{cfg}");
    }
    let md = std::fs::read_to_string(out.join("table_1x2_f3.md")).unwrap();
    assert!(md.contains("only the first 3 usable frames"), "{md}");
    assert_eq!(row(&md, "A12").len(), 8);
    assert_ne!(md, std::fs::read_to_string(out.join("table_1x2.md")).unwrap());

    // Another seed trains the row again, in a folder of its own, from other weights.
    lifelong(&out, "A1", &["--seed", "2"]);
    let cfg = std::fs::read_to_string(out.join("runs/1x2_s2/00_A1/train_config.toml")).unwrap();
    assert!(cfg.contains("seed = 2") && cfg.contains("seed = 43"), "{cfg}");
    let losses =
        |b: &str| -> Vec<String> { log(b).lines().skip(1).map(|l| l.split(',').nth(2).unwrap().to_string()).collect() };
    assert_eq!(losses("1x2_s2").len(), 2);
    assert_ne!(losses("1x2_s2"), losses("1x2"));
    assert!(std::fs::read_to_string(out.join("table_1x2_s2.md")).unwrap().contains("seed 2"));

    // Several seeds: each seed's rows (here both already trained: reused, and seed 1's
    // re-evaluated at the default stride), and the table of their mean ± standard deviation,
    // whose numbers are those of the two seeds' tables.
    let o = lifelong(&out, "A1", &["--seed", "1,2"]);
    let text = String::from_utf8_lossy(&o.stdout).to_string();
    assert!(text.contains("seed 1\n") && text.contains("seed 2\n") && !text.contains(" steps in "), "{text}");
    assert!(text.contains("table_1x2_seeds1-2.md"), "{text}");
    let spread = std::fs::read_to_string(out.join("table_1x2_seeds1-2.md")).unwrap();
    assert!(spread.contains("mean ± sample standard deviation") && spread.contains("(1, 2:"), "{spread}");
    let table_json = |name: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(out.join(format!("{name}.json"))).unwrap()).unwrap()
    };
    let total = |name: &str| -> f64 { table_json(name)["rows"][0]["worlds"][0][1]["total"].as_f64().unwrap() };
    let (t1, t2) = (total("table_1x2"), total("table_1x2_s2"));
    let j = table_json("table_1x2_seeds1-2");
    assert_eq!(j["seeds"], serde_json::json!([1, 2]));
    let atrium = &j["rows"][0]["worlds"]["Atrium"];
    assert_eq!(atrium["by_seed"]["1"]["total"].as_f64().unwrap(), t1);
    assert_eq!(atrium["by_seed"]["2"]["total"].as_f64().unwrap(), t2);
    let (m, sd) = (atrium["mean"]["total"].as_f64().unwrap(), atrium["std"]["total"].as_f64().unwrap());
    assert!((m - (t1 + t2) / 2.0).abs() < 1e-9, "{atrium}");
    assert!((sd - (t1 - t2).abs() / 2f64.sqrt()).abs() < 1e-9, "{atrium}");
    assert!(spread.contains("| A1 | 1 | 2 |") && spread.contains(&format!("{m:.1} ± {sd:.1} |")), "{spread}");
    assert!(spread.contains("| *GtSOGM* | - | - |"), "{spread}");

    // The steady recipe trains the row again in a folder of its own: its model is the weight
    // average (the trained weights beside it), its rate warms up, its table says so.
    lifelong(&out, "A1", &["--recipe", "steady"]);
    let dir_s = out.join("runs/1x2_steady/00_A1");
    assert!(dir_s.join("model_train.bpk").is_file() && dir_s.join("model.bpk").is_file());
    let cfg = std::fs::read_to_string(dir_s.join("train_config.toml")).unwrap();
    assert!(cfg.contains("warmup_steps = 300") && cfg.contains("ema_decay = 0.995"), "{cfg}");
    let lr0: f64 = log("1x2_steady").lines().nth(1).unwrap().split(',').nth(6).unwrap().parse().unwrap();
    assert!((lr0 - 0.01 / 300.0).abs() < 1e-12, "{lr0}");
    let md = std::fs::read_to_string(out.join("table_1x2_steady.md")).unwrap();
    assert!(md.contains("warm-up over the first 300 steps") && md.contains("decay 0.995"), "{md}");
    assert_eq!(table_json("table_1x2_steady")["ema_decay"], serde_json::json!(0.995));

    // An unknown row is a clear error.
    let o = Command::new(env!("CARGO_BIN_EXE_foresee"))
        .args(["experiment", "lifelong", "--quick", "--rows", "A9", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("A9") && err.contains("A+H+S20%"), "{err}");
    // So is a seed given twice.
    let o = Command::new(env!("CARGO_BIN_EXE_foresee"))
        .args(["experiment", "lifelong", "--quick", "--rows", "A1", "--seed", "2,3,2", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("seed 2 is given twice"), "{err}");
}
