//! Every shipped evaluation config loads: its keys, methods, dataset and
//! trained policies (cards verified) check, without running an episode.

#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use std::path::PathBuf;

#[test]
fn every_shipped_eval_config_loads() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../..");
    // Configs name the dataset and the models relative to the repository.
    std::env::set_current_dir(&root).unwrap();
    let mut configs: Vec<PathBuf> = [
        "configs/paper.toml",
        "configs/baselines.toml",
        "configs/headroom.toml",
        "configs/beyond.toml",
        "configs/beyond-lambda.toml",
    ]
    .iter()
    .map(PathBuf::from)
    .collect();
    for dir in ["configs/generalisation", "configs/prior", "configs/belief"] {
        let mut more: Vec<PathBuf> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| p.extension().is_some_and(|e| e == "toml"))
            .collect();
        // configs/belief holds one train config: checked below.
        more.retain(|p| !p.ends_with("rl21-learned.toml"));
        more.sort();
        assert!(!more.is_empty(), "{dir}");
        configs.extend(more);
    }
    for c in &configs {
        if let Err(e) = ipp_experiment::eval::EvalPlan::load(c) {
            panic!("{}: {e}", c.display());
        }
    }
    assert!(configs.len() >= 27, "{}", configs.len());
    // The belief issue's train config: its dataset, belief and settings.
    let train = PathBuf::from("configs/belief/rl21-learned.toml");
    if let Err(e) = ipp_experiment::train::check(&train) {
        panic!("{}: {e}", train.display());
    }
}
