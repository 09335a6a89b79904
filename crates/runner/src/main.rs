//! `ipp`: the experiment runner of the ipp toolkit.
//!
//! A thin command-line wiring of the library crates. Subcommands:
//!
//! * `ipp krige --input IN.json --output OUT.json`: Ordinary Kriging of a
//!   JSON sample file onto a grid (see [`krige`] for the schema);
//! * `ipp dataset build --config C [--out DIR]`, `ipp dataset synth --config
//!   C [--out DIR]`, `ipp dataset show [--dataset DIR] --instance K [--png
//!   FILE]`: field datasets (see [`dataset`]);
//! * `ipp train --config C [--out DIR]`, `ipp train --resume DIR`: DQN
//!   training of a planner-selection policy (see [`train`]);
//! * `ipp bench krige|episode|reward-ablation|dqn`: timings and ablations.
//!
//! Exit status: 0 on success, 2 for bad input (one line on stderr naming
//! the file and the field), 1 for anything else.

/// `println!` that ignores a closed stdout (`ipp ... | head`) instead of
/// panicking.
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

// Kriging refits allocate a few dozen small buffers per sample; mimalloc
// serves them several times faster than the system allocator.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

mod bench;
mod dataset;
mod eval;
mod krige;
mod train;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Informative path planning experiments.
#[derive(Debug, Parser)]
#[command(name = "ipp", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Ordinary Kriging of samples in a JSON file onto a regular grid.
    Krige {
        /// Input JSON: xs, ys, zs, optional model, variogram and grid.
        #[arg(long)]
        input: PathBuf,
        /// Output JSON (written atomically).
        #[arg(long)]
        output: PathBuf,
    },
    /// Field datasets: build the Intel Lab fields, draw synthetic ones, show one.
    Dataset {
        #[command(subcommand)]
        what: DatasetCommand,
    },
    /// Evaluate planners: methods x fields x runs, tables and figures.
    Eval {
        /// TOML config (e.g. configs/baselines.toml).
        #[arg(long)]
        config: PathBuf,
        /// Output folder (default `results/<config name>/`).
        #[arg(long)]
        out: Option<PathBuf>,
    },
    /// Train a planner-selection policy (DQN) from a config, or resume a run.
    Train {
        /// TOML config of a new run (e.g. configs/rl/rl21.toml).
        #[arg(long, conflicts_with = "resume")]
        config: Option<PathBuf>,
        /// Run folder to continue from its newest checkpoint (its
        /// config.toml is used).
        #[arg(long)]
        resume: Option<PathBuf>,
        /// Run folder of a new run (default `runs/<config name>/`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Stop (with a checkpoint, and the weights so far in model.bpk +
        /// model.json) after the episode that reaches this many environment
        /// steps; `--resume` continues later. With `--resume` and a value at
        /// or below the checkpoint's steps, only exports its weights.
        #[arg(long)]
        until: Option<u64>,
        /// Only check the config (and its dataset) and exit; trains nothing.
        #[arg(long, requires = "config", conflicts_with_all = ["resume", "until", "out"])]
        check: bool,
        /// Only redraw DIR/learning_curve.png from a run's CSVs (a run in
        /// progress included) and exit.
        #[arg(long, conflicts_with_all = ["config", "resume", "until", "out"])]
        plot: Option<PathBuf>,
    },
    /// Benchmarks.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
}

#[derive(Debug, Subcommand)]
enum DatasetCommand {
    /// Build the Intel Berkeley Lab fields from a config.
    Build {
        /// TOML config (e.g. configs/dataset/intel-lab.toml).
        #[arg(long)]
        config: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "datasets/intel-lab")]
        out: PathBuf,
    },
    /// Print a field's statistics and optionally draw it as a PNG heatmap.
    Show {
        /// Dataset folder.
        #[arg(long, default_value = "datasets/intel-lab")]
        dataset: PathBuf,
        /// Instance index.
        #[arg(long)]
        instance: usize,
        /// Heatmap PNG to write.
        #[arg(long)]
        png: Option<PathBuf>,
    },
    /// Draw seeded Gaussian random fields from a config.
    Synth {
        /// TOML config (e.g. configs/dataset/synth.toml).
        #[arg(long)]
        config: PathBuf,
        /// Output folder.
        #[arg(long, default_value = "datasets/synth")]
        out: PathBuf,
    },
}

#[derive(Debug, Subcommand)]
enum BenchCommand {
    /// DQN speed with the paper's network on the IPP environment (RL-21):
    /// env steps (acting at batch 1 + the step with every hypothetical
    /// fit), batch-32 train steps, acting alone.
    Dqn {
        /// Dataset folder (train fields).
        #[arg(long, default_value = "datasets/intel-lab")]
        dataset: PathBuf,
        /// Environment steps to time.
        #[arg(long, default_value_t = 48)]
        env_steps: usize,
        /// Train steps to time.
        #[arg(long, default_value_t = 5)]
        train_steps: usize,
        /// burn backend: flex (default), or ndarray / libtorch where built
        /// with their features.
        #[arg(long, default_value = "flex")]
        backend: ipp_dqn::Backend,
    },
    /// The reward's C ablation: normalised and raw RMSE after every RL
    /// decision under random LS-3/LS-2/LS-1 actions on the train fields,
    /// and for candidate C the share of steps where C - RMSE <= 0.
    RewardAblation {
        /// Dataset folder (its default split's train fields are used).
        #[arg(long, default_value = "datasets/intel-lab")]
        dataset: PathBuf,
        /// Episodes per train field.
        #[arg(long, default_value_t = 2)]
        runs: usize,
    },
    /// One GS episode (3 seeds + 12 GS samples, OK refitted after each) on
    /// a dataset field, timed.
    Episode {
        /// Dataset folder.
        #[arg(long, default_value = "datasets/intel-lab")]
        dataset: PathBuf,
        /// Dataset instance.
        #[arg(long, default_value_t = 0)]
        field: usize,
        /// Repetitions.
        #[arg(long, default_value_t = 100)]
        reps: usize,
    },
    /// Fit + predict a 32x32 grid on N random points of a smooth field.
    Krige {
        /// Number of sample points (2..=1024).
        #[arg(long, default_value_t = 15)]
        points: usize,
        /// Repetitions (at least 1).
        #[arg(long, default_value_t = 200)]
        reps: usize,
        /// Seed of the random point set.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Also write the point set, in `ipp krige`'s input format (to time
        /// another implementation on the same points).
        #[arg(long)]
        save_points: Option<PathBuf>,
    },
}

/// A user-input error: reported as one line, exit status 2.
#[derive(Debug)]
pub struct InputError(pub String);

impl std::fmt::Display for InputError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for InputError {}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Krige { input, output } => krige::run(&input, &output),
        Command::Dataset { what } => match what {
            DatasetCommand::Build { config, out } => dataset::build(&config, &out),
            DatasetCommand::Show {
                dataset,
                instance,
                png,
            } => dataset::show(&dataset, instance, png.as_deref()),
            DatasetCommand::Synth { config, out } => dataset::synth(&config, &out),
        },
        Command::Eval { config, out } => eval::run(&config, out.as_deref()),
        Command::Train {
            config,
            resume,
            out,
            until,
            check,
            plot,
        } => match (plot, config.as_deref()) {
            (Some(dir), _) => train::plot_learning_curve(&dir).map(|p| say!("{}", p.display())),
            (None, Some(c)) if check => train::check_only(c),
            (None, _) => train::run(config.as_deref(), resume.as_deref(), out.as_deref(), until),
        },
        Command::Bench {
            what:
                BenchCommand::Dqn {
                    dataset,
                    env_steps,
                    train_steps,
                    backend,
                },
        } => bench::dqn(&dataset, env_steps, train_steps, backend),
        Command::Bench {
            what: BenchCommand::RewardAblation { dataset, runs },
        } => bench::reward_ablation(&dataset, runs),
        Command::Bench {
            what:
                BenchCommand::Episode {
                    dataset,
                    field,
                    reps,
                },
        } => bench::episode(&dataset, field, reps),
        Command::Bench {
            what:
                BenchCommand::Krige {
                    points,
                    reps,
                    seed,
                    save_points,
                },
        } => bench::krige(points, reps, seed, save_points.as_deref()),
    }
}

fn main() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            // clap prints help/version to stdout (exit 0) and errors to stderr.
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return ExitCode::from(code);
        }
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            if let Some(input) = e.downcast_ref::<InputError>() {
                eprintln!("error: {input}");
                ExitCode::from(2)
            } else {
                eprintln!("error: {e:#}");
                ExitCode::from(1)
            }
        }
    }
}
