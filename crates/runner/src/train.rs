//! `ipp train`: a training session of `ipp-experiment` with a progress bar.

use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use ipp_experiment::ExperimentError;
use ipp_experiment::train::{Outcome, Progress, Start, TrainObserver};

/// The progress bar of a training session, and the stop flag that SIGTERM
/// and SIGINT raise.
struct Bar(Option<indicatif::ProgressBar>, Arc<AtomicBool>);

impl TrainObserver for Bar {
    fn begin(&mut self, timesteps: u64, total: u64, resumed: Option<&str>) {
        if let Some(note) = resumed {
            eprintln!("ipp train: {note}");
        }
        let bar = crate::eval::bar(
            total,
            "ipp train",
            "{prefix} [{bar:30}] {pos}/{len} steps ({elapsed}, eta {eta}) {msg}",
        );
        bar.set_position(timesteps);
        bar.reset_eta();
        self.0 = Some(bar);
    }

    fn stop_requested(&self) -> bool {
        self.1.load(Ordering::Relaxed)
    }

    fn episode(&mut self, p: &Progress) {
        if let Some(bar) = &self.0 {
            bar.set_position(p.row.timesteps);
            bar.set_message(format!(
                "{:.1} steps/s, ep {} reward {:.3e} rmse {:.3}",
                p.steps_per_s, p.row.episode, p.row.reward, p.row.final_rmse
            ));
        }
    }
}

/// Runs `ipp train --config C [--out DIR]` or `ipp train --resume DIR`.
pub fn run(
    config: Option<&Path>,
    resume: Option<&Path>,
    out: Option<&Path>,
    until: Option<u64>,
) -> anyhow::Result<()> {
    let input = |m: &str| ExperimentError::Input(m.into());
    let start = match (config, resume) {
        (Some(c), None) => Start::New {
            config: c.to_path_buf(),
            run_dir: out.map_or_else(|| Start::default_run_dir(c), Path::to_path_buf),
        },
        (None, Some(_)) if out.is_some() => {
            return Err(input("--out does not apply to --resume (the run folder is DIR)").into());
        }
        (None, Some(d)) => Start::Resume {
            run_dir: d.to_path_buf(),
        },
        _ => {
            return Err(
                input("give either --config C (a new run) or --resume DIR (continue one)").into(),
            );
        }
    };
    let run_dir = match &start {
        Start::New { run_dir, .. } | Start::Resume { run_dir } => run_dir.clone(),
    };
    // SIGTERM (Slurm's preemption warning, `--signal`) or SIGINT: finish
    // the episode, checkpoint, write the weights so far and exit; a second
    // one ends the process at once.
    let stop = crate::signals::stop_flag()?;
    let mut bar = Bar(None, stop.clone());
    let outcome = ipp_experiment::train::train(&start, until, &mut bar);
    if let Some(b) = &bar.0 {
        b.finish_and_clear();
    }
    let model = run_dir.join("model.bpk");
    match outcome? {
        Outcome::Exported {
            checkpoint,
            timesteps,
        } => say!(
            "{} holds {timesteps} steps (--until {}): wrote {} and model.json, no training",
            checkpoint.display(),
            until.unwrap_or(timesteps),
            model.display()
        ),
        Outcome::Stopped {
            timesteps,
            episodes,
        } => say!(
            "stopped at {timesteps} steps ({episodes} episodes), weights in {}; continue with: ipp train --resume {}",
            model.display(),
            run_dir.display()
        ),
        Outcome::Finished {
            timesteps,
            episodes,
            gradient_steps,
            seconds,
            last_validation,
        } => {
            say!(
                "trained {timesteps} steps ({episodes} episodes, {gradient_steps} gradient steps) in {seconds:.1} s this session; last validation: {}",
                last_validation.map_or("none".to_string(), |v| format!(
                    "final RMSE {:.4}, distance {:.1}",
                    v.mean_final_rmse, v.mean_final_distance
                ))
            );
            say!("weights: {}", model.display());
        }
    }
    Ok(())
}
