//! `foresee experiment generalize --quick` end to end on one generated world: the table, the
//! world's row, and the resume.
#![allow(clippy::unwrap_used)]

use std::process::Command;

#[test]
fn one_generated_world_gives_its_row_and_a_second_run_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("gen");
    let run = || {
        let o = Command::new(env!("CARGO_BIN_EXE_foresee"))
            .args(["experiment", "generalize", "--quick", "--worlds", "1", "--seed", "950", "--quiet", "--out"])
            .arg(&out)
            .output()
            .unwrap();
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        assert!(o.status.success(), "{text}\n{}", String::from_utf8_lossy(&o.stderr));
        text
    };
    let first = run();
    assert!(first.contains("| random:offices:950 |"), "{first}");
    let table = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert!(table.contains("| random:offices:950 |") && table.contains("Spread over the worlds"), "{table}");
    let rows: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("table.json")).unwrap()).unwrap();
    let row = &rows[0];
    assert_eq!(row["spec"], "random:offices:950");
    for k in 0..4 {
        let iou = row["iou"][k].as_f64().unwrap();
        assert!(iou > 0.3 && iou <= 1.0, "class {k}: IoU {iou}");
    }
    assert!(row["loc_ate_m"].as_f64().unwrap() < 0.5, "{row}");
    assert_eq!(row["nav"].as_array().unwrap().len(), 3, "{row}");
    // a second run finds the world done
    let second = run();
    assert!(second.contains("done before, skipped"), "{second}");
    assert_eq!(std::fs::read_to_string(out.join("table.md")).unwrap(), table);
}
