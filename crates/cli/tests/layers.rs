//! The workspace's layering (ARCHITECTURE.md, "Dependency graph"): each crate may depend only
//! on the workspace crates listed for it here. A new dependency between crates, or a new
//! crate, fails this test until ARCHITECTURE.md and this table say where it belongs.
#![allow(clippy::unwrap_used)]

use std::collections::{BTreeMap, BTreeSet};

/// Crate → the workspace crates it may use (normal dependencies; dev-dependencies are free).
const ALLOWED: &[(&str, &[&str])] = &[
    ("foresee-core", &[]),
    ("foresee-viz", &[]),
    ("foresee-io", &["core"]),
    ("foresee-lidar", &["core"]),
    ("foresee-slam", &["core"]),
    ("foresee-ray", &["core"]),
    ("foresee-morpho", &["core"]),
    ("foresee-sogm", &["core"]),
    ("foresee-risk", &["core", "sogm"]),
    ("foresee-plan", &["core", "risk"]),
    ("foresee-sim", &["core", "lidar"]),
    ("foresee-net", &["core", "io", "sogm", "viz"]),
    ("foresee-annotate", &["core", "io", "slam", "ray", "morpho"]),
    ("foresee-record", &["core", "io", "lidar", "sim", "viz"]),
    ("foresee-nav", &["core", "io", "lidar", "sim", "record", "sogm", "risk", "plan", "viz"]),
    ("foresee-ros", &["core", "io"]),
    ("foresee-export", &["core", "io", "record", "sogm"]),
    (
        "foresee-pipeline",
        &["core", "io", "lidar", "sim", "record", "slam", "annotate", "net", "sogm", "risk", "nav", "viz"],
    ),
    ("foresee-rosnode", &["core", "ros", "pipeline", "risk", "sim", "lidar", "record", "plan"]),
    (
        "foresee",
        &[
            "core", "io", "lidar", "sim", "record", "slam", "ray", "morpho", "annotate", "net", "sogm", "risk", "plan",
            "nav", "export", "ros", "pipeline", "rosnode", "viz",
        ],
    ),
];

#[test]
fn crates_depend_only_on_their_lower_layers() {
    let out = std::process::Command::new(env!("CARGO"))
        .args(["metadata", "--no-deps", "--format-version", "1", "--offline"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let members: BTreeSet<String> =
        meta["packages"].as_array().unwrap().iter().map(|p| p["name"].as_str().unwrap().to_string()).collect();
    let allowed: BTreeMap<&str, BTreeSet<String>> =
        ALLOWED.iter().map(|(k, v)| (*k, v.iter().map(|d| format!("foresee-{d}")).collect())).collect();
    let mut wrong = Vec::new();
    for p in meta["packages"].as_array().unwrap() {
        let name = p["name"].as_str().unwrap();
        let Some(ok) = allowed.get(name) else {
            wrong.push(format!("{name}: a crate without a layer (add it to ARCHITECTURE.md and this table)"));
            continue;
        };
        for d in p["dependencies"].as_array().unwrap() {
            let dep = d["name"].as_str().unwrap();
            let normal = d["kind"].is_null() || d["kind"] == "build";
            if normal && members.contains(dep) && !ok.contains(dep) {
                wrong.push(format!("{name} depends on {dep}, which its layer may not use"));
            }
        }
    }
    assert!(wrong.is_empty(), "{}", wrong.join("\n"));
    // the table names no crate that is gone
    for k in allowed.keys() {
        assert!(members.contains(*k), "{k} is in the table but not in the workspace");
    }
}
