//! Builds the map and annotates sessions of a dataset, printing the per-stage timings and the
//! evaluation (the library without the CLI):
//! `cargo run --release -p foresee-annotate --example annotate_run -- <root> <mapping> <refine,…|-> <session,…> [ray_every]`

use foresee_annotate::{
    AnnotateConfig, AnnotateOptions, LoadedMap, MapBuildConfig, MapBuildOptions, annotate_sessions, build_map,
    evaluate_session,
};
use foresee_io::Dataset;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 5 {
        return Err("usage: annotate_run <root> <mapping> <refine,…|-> <session,…> [map_ray_every]".into());
    }
    let dataset = Dataset::open(&args[1])?;
    let refine: Vec<String> = if args[3] == "-" { Vec::new() } else { args[3].split(',').map(String::from).collect() };
    let sessions: Vec<String> = args[4].split(',').map(String::from).collect();
    let mut mcfg = MapBuildConfig::default();
    if let Some(k) = args.get(5) {
        mcfg.ray_every_frames = k.parse()?;
    }
    let opts = MapBuildOptions {
        mapping: args[2].clone(),
        refine,
        map_name: None,
        use_gt_poses: false,
        poses: None,
        force: false,
        seed: 0,
    };
    let t0 = std::time::Instant::now();
    let r = build_map(&dataset, &mcfg, &opts, &|_| {})?;
    println!("map: {} (skipped {}), {:.1} s: {:?}", r.path.display(), r.skipped, t0.elapsed().as_secs_f64(), r);
    let cfg = AnnotateConfig::default();
    let t1 = std::time::Instant::now();
    let map = LoadedMap::load(&dataset, Some(&r.map), &cfg)?;
    println!("map load + trees {:.1} s", t1.elapsed().as_secs_f64());
    let t0 = std::time::Instant::now();
    let reports =
        annotate_sessions(&dataset, &sessions, &map, &cfg, &AnnotateOptions { force: true, seed: 0 }, &|_| {});
    println!("annotate wall {:.1} s", t0.elapsed().as_secs_f64());
    for rep in &reports {
        println!("{}", serde_json::to_string(rep)?);
        let e = evaluate_session(&dataset, &rep.session)?;
        println!("uncertain {:.3}", e.confusion.uncertain_fraction());
        for c in e.confusion.classes() {
            println!(
                "  {:<10} iou {:?} p {:?} r {:?} n {} unc {}",
                c.label, c.iou, c.precision, c.recall, c.truth_points, c.uncertain_points
            );
        }
        println!("  confusion {:?}", e.confusion.counts);
        if let Some(s) = e.sogm {
            println!("  sogm {:?} coverage {:?} false/frame {:.3}", s, s.coverage(), s.false_area_per_frame_m2());
        }
    }
    Ok(())
}
