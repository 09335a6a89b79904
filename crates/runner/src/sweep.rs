//! `ipp sweep`: a sweep of `ipp-experiment` run as a local pool of child
//! processes (one bar per run) or written as a Slurm array script.

use std::path::Path;
use std::process::{Command, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use ipp_experiment::ExperimentError;
use ipp_experiment::sweep::{PointState, Sweep};

/// The steps a run has logged (the last row of its train.csv, read by
/// `ipp-experiment`'s typed, bounded reader).
fn logged_steps(run: &Path) -> u64 {
    ipp_experiment::train::RunFolder::new(run)
        .read_rows::<ipp_experiment::train::TrainRow>("train.csv")
        .ok()
        .and_then(|rows| rows.last().map(|r| r.timesteps))
        .unwrap_or(0)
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
        let root = std::env::current_dir()?;
        let script = sweep.write_slurm_script(&dir, &exe, &root)?;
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
        return Ok(());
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
    let jobs = jobs.clamp(1, todo.len());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = (cores / jobs).max(1);
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs)?;
    // SIGINT/SIGTERM: start no more points (a terminal's Ctrl-C reaches
    // the running children too; each checkpoints and stops).
    // Passed on to the running points by closing their standard input
    // (crate::signals); if this process dies the kernel closes it.
    let stop = crate::signals::stop_flag()?;
    let bars = indicatif::MultiProgress::new();
    let next = AtomicUsize::new(0);
    let failed = Mutex::new(Vec::new());
    let running: Mutex<Vec<(usize, indicatif::ProgressBar)>> = Mutex::new(Vec::new());
    let done = AtomicUsize::new(0);
    std::thread::scope(|s| -> anyhow::Result<()> {
        // The bars follow each running point's train.csv.
        s.spawn(|| {
            while done.load(Ordering::Relaxed) < jobs {
                for (i, bar) in running.lock().unwrap_or_else(|e| e.into_inner()).iter() {
                    bar.set_position(logged_steps(&dir.join(&sweep.points[*i].name)));
                }
                std::thread::sleep(Duration::from_millis(500));
            }
        });
        for _ in 0..jobs {
            s.spawn(|| {
                loop {
                    if stop.load(Ordering::Relaxed) {
                        break;
                    }
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&i) = todo.get(k) else { break };
                    let p = &sweep.points[i];
                    let total = ipp_experiment::sweep::total_steps(&Sweep::point_config(&dir, p));
                    let bar = bars.add(crate::eval::bar(
                        total,
                        "",
                        "{prefix:>24} [{bar:30}] {pos}/{len} steps ({elapsed}, eta {eta})",
                    ));
                    bar.set_prefix(p.name.clone());
                    running
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .push((i, bar.clone()));
                    let log = std::fs::OpenOptions::new()
                        .create(true)
                        .append(true)
                        .open(logs.join(format!("{}.log", p.name)));
                    let status = log.and_then(|log| {
                        let err = log.try_clone()?;
                        let mut child = Command::new(&exe)
                            .args(["sweep", "point", "--config"])
                            .arg(config)
                            .arg("--out")
                            .arg(&dir)
                            .args(["--index", &i.to_string()])
                            .env("RAYON_NUM_THREADS", threads.to_string())
                            .env(crate::signals::STOP_ON_EOF, "1")
                            .stdin(Stdio::piped())
                            .stdout(log)
                            .stderr(err)
                            .spawn()?;
                        let mut pipe = child.stdin.take();
                        let status = loop {
                            match child.try_wait() {
                                Ok(Some(s)) => break Ok(s),
                                Ok(None) => {}
                                Err(e) => break Err(e),
                            }
                            if stop.load(Ordering::Relaxed) {
                                // The point checkpoints and stops.
                                drop(pipe.take());
                            }
                            std::thread::sleep(Duration::from_millis(100));
                        };
                        drop(pipe);
                        status
                    });
                    bar.set_position(logged_steps(&dir.join(&p.name)));
                    let state = ipp_experiment::sweep::point_state(&dir.join(&p.name));
                    match status {
                        Ok(s) if s.success() && state == PointState::Finished => bar.finish(),
                        Ok(s) if s.success() => {
                            bar.abandon_with_message("stopped");
                            failed
                                .lock()
                                .unwrap_or_else(|e| e.into_inner())
                                .push(format!("{} (stopped with a checkpoint)", p.name));
                        }
                        other => {
                            bar.abandon_with_message("failed");
                            failed
                                .lock()
                                .unwrap_or_else(|e| e.into_inner())
                                .push(format!(
                                    "{} ({}; see logs/{}.log)",
                                    p.name,
                                    match other {
                                        Ok(s) => s.to_string(),
                                        Err(e) => e.to_string(),
                                    },
                                    p.name
                                ));
                        }
                    }
                    running
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .retain(|(j, _)| *j != i);
                }
                done.fetch_add(1, Ordering::Relaxed);
            });
        }
        Ok(())
    })?;
    let failed = failed.into_inner().unwrap_or_else(|e| e.into_inner());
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
