//! Adds the checksums `ipp eval` verifies (`weights_sha256`, `card_sha256`)
//! to the model card of a weights file written before ipp kept them:
//!
//! ```sh
//! cargo run --release -p ipp-experiment --example seal_card -- models/rl21.bpk
//! ```
//!
//! Only for cards you trust: sealing vouches that the card describes these
//! weights.

use std::path::PathBuf;
use std::process::ExitCode;

use ipp_experiment::ModelCard;

fn main() -> ExitCode {
    let paths: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    if paths.is_empty() {
        eprintln!("usage: seal_card WEIGHTS.bpk [...]");
        return ExitCode::from(2);
    }
    for weights in &paths {
        let card = ModelCard::path_of(weights);
        let sealed = ModelCard::read(&card).and_then(|mut c| {
            c.weights_sha256 = None;
            c.card_sha256 = None;
            c.write_sealed(weights)
        });
        if let Err(e) = sealed {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
        println!("sealed {}", card.display());
    }
    ExitCode::SUCCESS
}
