//! The local engine of `ipp sweep`: a pool of child processes, one
//! `ipp sweep point` per point, `jobs` at a time, each with its share of
//! the cores, its output in `logs/<point>.log`, and its standard input a
//! pipe that passes a stop on (the child checkpoints and stops when the
//! pipe closes: when [`run`] is asked to stop, or when this process dies,
//! even by `kill -9`, since the kernel closes the pipe). What the caller
//! shows of it (bars, lines) it draws from a [`PoolObserver`].

use std::path::Path;
use std::process::{Command, ExitStatus, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::time::Duration;

use super::{PointState, Sweep, point_state, total_steps};
use crate::error::{ExperimentError, Result};

/// The environment variable that tells `ipp sweep point` that its
/// standard input is its sweep's pipe (`"1"`): its end is a stop request.
pub const STOP_ON_EOF: &str = "IPP_STOP_ON_STDIN_EOF";

/// How often running points' progress is read and a stop looked for.
const POLL: Duration = Duration::from_millis(100);

/// How a point's process ended.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum PointOutcome {
    /// Its run finished.
    Finished,
    /// It exited cleanly before the end (a stop: it left a checkpoint).
    Stopped,
    /// It failed or could not start (why, with its log's name).
    Failed(String),
}

/// What the pool tells its caller; called from the pool's threads.
pub trait PoolObserver: Sync {
    /// Point `index` (named `name`, training `total` steps) started.
    fn started(&self, index: usize, name: &str, total: u64);
    /// Point `index` has logged `steps` steps (every half second while it
    /// runs).
    fn progress(&self, index: usize, steps: u64);
    /// Point `index` ended, having logged `steps` steps.
    fn ended(&self, index: usize, steps: u64, outcome: &PointOutcome);
}

/// The steps a run has logged (the last row of its train.csv, read by the
/// typed, bounded reader; 0 before the first).
pub fn logged_steps(run: &Path) -> u64 {
    crate::train::RunFolder::new(run)
        .read_rows::<crate::train::TrainRow>("train.csv")
        .ok()
        .and_then(|rows| rows.last().map(|r| r.timesteps))
        .unwrap_or(0)
}

/// A local run of a prepared sweep.
pub struct Pool<'a> {
    /// The sweep.
    pub sweep: &'a Sweep,
    /// Its folder, prepared ([`Sweep::prepare`]).
    pub dir: &'a Path,
    /// The sweep file it was read from.
    pub config: &'a Path,
    /// The `ipp` binary the points run.
    pub exe: &'a Path,
    /// Points at a time.
    pub jobs: usize,
}

impl Pool<'_> {
    /// Runs the points `todo` as children of [`Pool::exe`],
    /// [`Pool::jobs`] at a time, each with `RAYON_NUM_THREADS` its share of
    /// the cores. Once `stop` is set no point starts and the running ones
    /// are asked to stop. Gives each point that did not finish, with why
    /// (empty: all finished).
    pub fn run(
        &self,
        todo: &[usize],
        stop: &AtomicBool,
        observer: &dyn PoolObserver,
    ) -> Result<Vec<String>> {
        run(self, todo, stop, observer)
    }
}

fn run(
    pool: &Pool<'_>,
    todo: &[usize],
    stop: &AtomicBool,
    observer: &dyn PoolObserver,
) -> Result<Vec<String>> {
    let (sweep, dir, jobs) = (pool.sweep, pool.dir, pool.jobs);
    if todo.is_empty() {
        return Ok(Vec::new());
    }
    let jobs = jobs.clamp(1, todo.len());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = (cores / jobs).max(1);
    let logs = dir.join("logs");
    std::fs::create_dir_all(&logs).map_err(|e| ExperimentError::io(&logs, e))?;
    let next = AtomicUsize::new(0);
    let unfinished = Mutex::new(Vec::new());
    let running: Mutex<Vec<usize>> = Mutex::new(Vec::new());
    let done = AtomicUsize::new(0);
    let lock = |m: &Mutex<Vec<usize>>| {
        m.lock()
            .unwrap_or_else(std::sync::PoisonError::into_inner)
            .clone()
    };
    std::thread::scope(|s| {
        // Progress: each running point's train.csv.
        s.spawn(|| {
            while done.load(Ordering::Relaxed) < jobs {
                for i in lock(&running) {
                    observer.progress(i, logged_steps(&dir.join(&sweep.points[i].name)));
                }
                std::thread::sleep(Duration::from_millis(500));
            }
        });
        for _ in 0..jobs {
            s.spawn(|| {
                while !stop.load(Ordering::Relaxed) {
                    let k = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&i) = todo.get(k) else { break };
                    running
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner)
                        .push(i);
                    if let Some(why) = run_point(pool, i, threads, stop, observer) {
                        unfinished
                            .lock()
                            .unwrap_or_else(std::sync::PoisonError::into_inner)
                            .push(why);
                    }
                    running
                        .lock()
                        .unwrap_or_else(std::sync::PoisonError::into_inner)
                        .retain(|&j| j != i);
                }
                done.fetch_add(1, Ordering::Relaxed);
            });
        }
    });
    Ok(unfinished
        .into_inner()
        .unwrap_or_else(std::sync::PoisonError::into_inner))
}

/// Runs point `i` of the pool's sweep (started, then waited for) and tells
/// `observer`; gives why it did not finish, if it did not.
fn run_point(
    pool: &Pool<'_>,
    i: usize,
    threads: usize,
    stop: &AtomicBool,
    observer: &dyn PoolObserver,
) -> Option<String> {
    let p = &pool.sweep.points[i];
    let run_dir = pool.dir.join(&p.name);
    observer.started(i, &p.name, total_steps(&Sweep::point_config(pool.dir, p)));
    let log = pool.dir.join("logs").join(format!("{}.log", p.name));
    let status = spawn_point(pool, i, threads, &log, stop);
    let outcome = match status {
        Ok(s) if s.success() && point_state(&run_dir) == PointState::Finished => {
            PointOutcome::Finished
        }
        Ok(s) if s.success() => PointOutcome::Stopped,
        Ok(s) => PointOutcome::Failed(format!("{s}; see logs/{}.log", p.name)),
        Err(e) => PointOutcome::Failed(format!("{e}; see logs/{}.log", p.name)),
    };
    observer.ended(i, logged_steps(&run_dir), &outcome);
    match outcome {
        PointOutcome::Finished => None,
        PointOutcome::Stopped => Some(format!("{} (stopped with a checkpoint)", p.name)),
        PointOutcome::Failed(why) => Some(format!("{} ({why})", p.name)),
    }
}

/// `ipp sweep point --config C --out DIR --index I` of the pool's binary,
/// its output appended
/// to `log`, its standard input a pipe closed when `stop` is set; waits
/// for it.
fn spawn_point(
    pool: &Pool<'_>,
    index: usize,
    threads: usize,
    log: &Path,
    stop: &AtomicBool,
) -> std::io::Result<ExitStatus> {
    let out = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)?;
    let err = out.try_clone()?;
    let mut child = Command::new(pool.exe)
        .args(["sweep", "point", "--config"])
        .arg(pool.config)
        .arg("--out")
        .arg(pool.dir)
        .args(["--index", &index.to_string()])
        .env("RAYON_NUM_THREADS", threads.to_string())
        .env(STOP_ON_EOF, "1")
        .stdin(Stdio::piped())
        .stdout(out)
        .stderr(err)
        .spawn()?;
    let mut pipe = child.stdin.take();
    loop {
        if let Some(s) = child.try_wait()? {
            return Ok(s);
        }
        if stop.load(Ordering::Relaxed) {
            // The point checkpoints and stops.
            drop(pipe.take());
        }
        std::thread::sleep(POLL);
    }
}
