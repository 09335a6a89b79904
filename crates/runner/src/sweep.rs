//! `ipp sweep`: a sweep of `ipp-experiment` run by its local pool of child
//! processes (`ipp_experiment::sweep::pool`; one bar per running point here)
//! or written as a Slurm array script and submitted.

use std::path::Path;
use std::process::Command;
use std::sync::Mutex;
use std::sync::atomic::Ordering;

use ipp_experiment::ExperimentError;
use ipp_experiment::sweep::pool::{PointOutcome, Pool, PoolObserver};
use ipp_experiment::sweep::{PointState, Sweep};

/// One bar per running point of the local pool.
struct Bars {
    multi: indicatif::MultiProgress,
    running: Mutex<Vec<(usize, indicatif::ProgressBar)>>,
}

impl Bars {
    fn bar(&self, index: usize) -> Option<indicatif::ProgressBar> {
        let running = self.running.lock().unwrap_or_else(|e| e.into_inner());
        running
            .iter()
            .find(|(i, _)| *i == index)
            .map(|(_, b)| b.clone())
    }
}

impl PoolObserver for Bars {
    fn started(&self, index: usize, name: &str, total: u64) {
        let bar = self.multi.add(crate::eval::bar(
            total,
            "",
            "{prefix:>24} [{bar:30}] {pos}/{len} steps ({elapsed}, eta {eta})",
        ));
        bar.set_prefix(name.to_string());
        self.running
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push((index, bar));
    }

    fn progress(&self, index: usize, steps: u64) {
        if let Some(bar) = self.bar(index) {
            bar.set_position(steps);
        }
    }

    fn ended(&self, index: usize, steps: u64, outcome: &PointOutcome) {
        if let Some(bar) = self.bar(index) {
            bar.set_position(steps);
            match outcome {
                PointOutcome::Finished => bar.finish(),
                PointOutcome::Stopped => bar.abandon_with_message("stopped"),
                PointOutcome::Failed(_) => bar.abandon_with_message("failed"),
            }
        }
        self.running
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .retain(|(i, _)| *i != index);
    }
}

/// Runs `ipp sweep --config S`.
pub fn run(
    config: &Path,
    out: Option<&Path>,
    slurm: bool,
    jobs: usize,
    dry_run: bool,
) -> anyhow::Result<()> {
    let sweep = Sweep::load(config)?;
    let dir = sweep.folder(out);
    let states = sweep.prepare(&dir)?;
    let exe = std::env::current_exe()?;
    if slurm {
        return submit(&sweep, &dir, &exe, dry_run);
    }
    let todo: Vec<usize> = (0..sweep.points.len())
        .filter(|&i| states[i] != PointState::Finished)
        .collect();
    say!(
        "{} points, {} finished, {} to run ({} at a time) in {}",
        sweep.points.len(),
        sweep.points.len() - todo.len(),
        todo.len(),
        jobs.max(1),
        dir.display()
    );
    if dry_run || todo.is_empty() {
        return Ok(());
    }
    // SIGINT/SIGTERM: start no more points; the running ones are asked to
    // checkpoint and stop (crate::signals).
    let stop = crate::signals::stop_flag()?;
    let bars = Bars {
        multi: indicatif::MultiProgress::new(),
        running: Mutex::new(Vec::new()),
    };
    let pool = Pool {
        sweep: &sweep,
        dir: &dir,
        config,
        exe: &exe,
        jobs,
    };
    let failed = pool.run(&todo, &stop, &bars)?;
    if !failed.is_empty() {
        anyhow::bail!(
            "{} point(s) did not finish: {}; run the sweep again to resume",
            failed.len(),
            failed.join(", ")
        );
    }
    if stop.load(Ordering::Relaxed) {
        anyhow::bail!("stopped by a signal; run the sweep again to resume");
    }
    say!(
        "all {} points finished; `ipp sweep report {}`",
        sweep.points.len(),
        dir.display()
    );
    Ok(())
}

/// `ipp sweep --engine slurm`: the array script written into `dir` and,
/// unless `dry_run`, submitted with `sbatch`.
fn submit(sweep: &Sweep, dir: &Path, exe: &Path, dry_run: bool) -> anyhow::Result<()> {
    let root = std::env::current_dir()?;
    let script = sweep.write_slurm_script(dir, exe, &root)?;
    if dry_run {
        say!(
            "{} points; wrote {} (not submitted)",
            sweep.points.len(),
            script.display()
        );
        return Ok(());
    }
    let r = Command::new("sbatch")
        .arg(&script)
        .output()
        .map_err(|e| ExperimentError::Input(format!("sbatch: {e} (is Slurm installed?)")))?;
    if !r.status.success() {
        anyhow::bail!(
            "sbatch {} failed: {}",
            script.display(),
            String::from_utf8_lossy(&r.stderr).trim()
        );
    }
    say!("{}", String::from_utf8_lossy(&r.stdout).trim());
    Ok(())
}

/// Runs `ipp sweep point`: point `index` started, resumed, or left as
/// finished.
pub fn point(config: &Path, out: Option<&Path>, index: usize) -> anyhow::Result<()> {
    let sweep = Sweep::load(config)?;
    let dir = sweep.folder(out);
    let states = sweep.prepare(&dir)?;
    let Some(p) = sweep.points.get(index) else {
        anyhow::bail!(ExperimentError::input(
            config,
            format!(
                "--index {index}: the sweep has {} points",
                sweep.points.len()
            )
        ));
    };
    let run = dir.join(&p.name);
    match states[index] {
        PointState::Finished => say!("{}: finished", p.name),
        PointState::Resume => crate::train::run(None, Some(&run), None, None)?,
        PointState::New => {
            crate::train::run(Some(&Sweep::point_config(&dir, p)), None, Some(&run), None)?
        }
    }
    Ok(())
}

/// Runs `ipp sweep report DIR [--test]`.
pub fn report(dir: &Path, test: bool) -> anyhow::Result<()> {
    if !test {
        say!("{}", ipp_experiment::sweep::report(dir)?);
        return Ok(());
    }
    let config = ipp_experiment::sweep::write_test_config(dir)?;
    crate::eval::run(&config, Some(&dir.join("test")))?;
    say!("{}", ipp_experiment::sweep::report_with_test(dir)?);
    Ok(())
}
