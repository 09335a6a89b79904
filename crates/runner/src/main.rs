//! `ipp`: the experiment runner of the ipp toolkit.
//!
//! A thin command line over `ipp-experiment`: it parses arguments (clap),
//! shows progress bars, prints what the library returns and sets the exit
//! status. Subcommands:
//!
//! * `ipp krige --input IN.json --output OUT.json`: Ordinary Kriging of a
//!   JSON sample file onto a grid (`ipp_experiment::krige` has the schema);
//! * `ipp dataset build --config C --out DIR`, `ipp dataset synth --config
//!   C [--out DIR]`, `ipp dataset show [--dataset DIR] --instance K [--png
//!   FILE]`: field datasets (`ipp_experiment::dataset`);
//! * `ipp eval --config C [--out DIR]`: methods x fields x runs, tables and
//!   figures (`ipp_experiment::eval`); `--shard K/N` runs part K of N of
//!   the episodes, `ipp eval merge --out DIR DIR_1 ... DIR_N` puts them
//!   together;
//! * `ipp train --config C [--out DIR]`, `ipp train --resume DIR`, with
//!   `--until N`, `--check` and `--plot DIR`: DQN training of a
//!   planner-selection policy (`ipp_experiment::train`);
//! * `ipp sweep --config S [--engine local|slurm] [--jobs N] [--out DIR]`,
//!   `ipp sweep report DIR`: sweeps of training runs
//!   (`ipp_experiment::sweep`);
//! * `ipp compare DIR_A:METHOD DIR_B:METHOD`: a paired comparison of two
//!   evaluations' methods over the same episodes;
//! * `ipp bench krige|episode|reward-ablation|dqn`: timings and ablations
//!   (`ipp_experiment::bench`).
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

mod eval;
mod signals;
mod sweep;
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
enum EvalCommand {
    /// Put the shards of one evaluation together: the tables and figures
    /// `ipp eval --config C` writes, byte-identical.
    Merge {
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// The shard folders, every part once.
        #[arg(required = true)]
        shards: Vec<PathBuf>,
    },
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
    #[command(subcommand_negates_reqs = true, args_conflicts_with_subcommands = true)]
    Eval {
        /// TOML config (e.g. configs/baselines.toml).
        #[arg(long, required = true)]
        config: Option<PathBuf>,
        /// Output folder (default `results/<config name>/`; with
        /// `--shard`, the shard's folder, default `results/<config
        /// name>.shard-K-of-N/`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Run only part K of N of the episodes (K/N, 1 <= K <= N) and
        /// write them to the output folder's shard.json; `ipp eval merge`
        /// puts the N parts together.
        #[arg(long)]
        shard: Option<ipp_experiment::eval::Shard>,
        #[command(subcommand)]
        merge: Option<EvalCommand>,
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
    /// One method of one evaluation against one of another, paired over
    /// the same (field, run) episodes: final RMSE and distance, paired
    /// t-tests.
    Compare {
        /// DIR:METHOD (an `ipp eval` results folder and a method in it).
        a: ipp_experiment::compare::Side,
        /// DIR:METHOD.
        b: ipp_experiment::compare::Side,
    },
    /// Several evaluations in one figure of final RMSE against distance:
    /// each one's CF frontier (its `CF p=...` methods) as a line, and the
    /// `--method`s as points.
    Frontiers {
        /// DIR:LABEL (an `ipp eval` results folder and its legend label).
        #[arg(required = true)]
        sides: Vec<ipp_experiment::frontiers::Labelled>,
        /// A method drawn as a point (repeat; default LS-2, Design).
        #[arg(long = "method")]
        methods: Vec<String>,
        /// The PNG to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// Benchmarks.
    Bench {
        #[command(subcommand)]
        what: BenchCommand,
    },
    /// A sweep of training runs: a base train config and a grid of
    /// overrides, one run per point, on this machine or as a Slurm array;
    /// again to resume (finished points are skipped).
    #[command(subcommand_negates_reqs = true, args_conflicts_with_subcommands = true)]
    Sweep {
        /// Sweep file (e.g. configs/sweeps/tiny.toml).
        #[arg(long, required = true)]
        config: Option<PathBuf>,
        /// Sweep folder (default: the file's `out`, else runs/sweeps/<name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Where the runs go: `local` (a pool of --jobs processes) or
        /// `slurm` (an sbatch array, submitted).
        #[arg(long, value_enum, default_value_t = Engine::Local)]
        engine: Engine,
        /// Concurrent runs of the local engine, each with its share of the
        /// cores (default 1).
        #[arg(long)]
        jobs: Option<usize>,
        /// Only prepare the folder and say what would run (slurm: write
        /// the sbatch script without submitting it).
        #[arg(long)]
        dry_run: bool,
        #[command(subcommand)]
        what: Option<SweepCommand>,
    },
}

/// Where a sweep's runs go.
#[derive(Copy, Clone, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Engine {
    /// Child processes on this machine.
    Local,
    /// A Slurm job array.
    Slurm,
}

#[derive(Debug, Subcommand)]
enum SweepCommand {
    /// One table over a sweep folder's points: each run's last validation,
    /// and per setting the mean and standard deviation across seeds
    /// (report.md, report.csv, report_settings.csv).
    Report {
        /// The sweep folder.
        dir: PathBuf,
        /// Also evaluate every finished point's final weights on the test
        /// split (DIR/test.toml into DIR/test/) and table them.
        #[arg(long)]
        test: bool,
    },
    /// Train point INDEX of a sweep: start it, resume it, or nothing if it
    /// finished (what each Slurm array task runs).
    Point {
        /// Sweep file.
        #[arg(long)]
        config: PathBuf,
        /// Sweep folder (as for `ipp sweep`).
        #[arg(long)]
        out: Option<PathBuf>,
        /// The point, from 0.
        #[arg(long)]
        index: usize,
    },
}

#[derive(Debug, Subcommand)]
enum DatasetCommand {
    /// Build the Intel Berkeley Lab fields from a config.
    Build {
        /// TOML config (e.g. configs/dataset/intel-lab.toml).
        #[arg(long)]
        config: PathBuf,
        /// Output folder, replaced as a whole (required: no default, so
        /// that the shipped datasets/intel-lab is rebuilt only when named).
        #[arg(long)]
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
        /// Environment steps to time (1 to 100 000).
        #[arg(long, default_value_t = 48, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=100_000))]
        env_steps: usize,
        /// Train steps to time (1 to 100 000).
        #[arg(long, default_value_t = 5, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=100_000))]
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
        /// Episodes per train field (1 to 1000).
        #[arg(long, default_value_t = 2, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=1000))]
        runs: usize,
    },
    /// The beliefs' calibration on a split's test fields: ordinary
    /// kriging, the drift prior and the learned Gaussian process, each
    /// mapping random 15-cell designs (the 3 seeds + 12): RMSE, z^2, 90%
    /// coverage, corr(sd, |error|).
    Belief {
        /// Dataset folder.
        #[arg(long, default_value = "datasets/intel-lab")]
        dataset: PathBuf,
        /// `random` or `blocked` (default: the dataset's default split).
        #[arg(long)]
        split: Option<String>,
        /// Principal components of the drift prior.
        #[arg(long, default_value_t = 1)]
        components: usize,
        /// Random designs per test field (1 to 100).
        #[arg(long, default_value_t = 1)]
        designs: usize,
        /// Designs of 15 random cells (default: the paper's 3 seeds + 12).
        #[arg(long)]
        all_random: bool,
        /// Seed of the designs and of the learned model's selection.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// The learned belief's build, one design's plan and its episode's
    /// maps, timed on one thread (the belief issue's planning time).
    Design {
        /// Dataset folder (repeat: each measured in turn, its lines beside
        /// the others', e.g. the lab's 32 x 32 and a 128 x 128 synthetic
        /// set).
        #[arg(long, default_value = "datasets/intel-lab")]
        dataset: Vec<PathBuf>,
        /// `random` or `blocked` (default: the dataset's default split).
        #[arg(long)]
        split: Option<String>,
        /// `dense` or `low-rank` (default: dense up to 4096 cells).
        #[arg(long)]
        storage: Option<String>,
        /// Repetitions (the best is reported).
        #[arg(long, default_value_t = 3)]
        reps: usize,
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
        /// Repetitions (1 to 1 000 000).
        #[arg(long, default_value_t = 100, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=1_000_000))]
        reps: usize,
    },
    /// Fit + predict a grid (default 32x32) on N random nodes of a smooth field.
    Krige {
        /// Number of sample points (2 to the grid's nodes, at most 10000;
        /// 50000 with --neighbors).
        #[arg(long, default_value_t = 15)]
        points: usize,
        /// Local kriging from the K nearest samples of each target
        /// (PyKrige's n_closest_points; default: global kriging).
        #[arg(long, value_name = "K")]
        neighbors: Option<usize>,
        /// The prediction grid, NX or NXxNY nodes (default 32x32).
        #[arg(long, default_value = "32x32", value_parser = parse_grid)]
        grid: (usize, usize),
        /// Threads of the prediction, 1 to 1024 (default: rayon's global
        /// pool).
        #[arg(long, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=1024))]
        threads: Option<usize>,
        /// Move the samples off the grid nodes (the scattered-sample path).
        #[arg(long)]
        scattered: bool,
        /// Repetitions (1 to 1 000 000).
        #[arg(long, default_value_t = 200, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=1_000_000))]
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

/// `--grid NX` or `NXxNY`.
fn parse_grid(s: &str) -> Result<(usize, usize), String> {
    let parse = |t: &str| {
        t.parse::<usize>()
            .map_err(|_| format!("expected NX or NXxNY (e.g. 500x500), got {s:?}"))
    };
    match s.split_once(['x', 'X']) {
        Some((a, b)) => Ok((parse(a)?, parse(b)?)),
        None => {
            let n = parse(s)?;
            Ok((n, n))
        }
    }
}

/// Prints every line.
fn say_all(lines: &[String]) {
    for l in lines {
        say!("{l}");
    }
}

// Long: a match arm per subcommand.
fn run(cli: Cli) -> anyhow::Result<()> {
    use ipp_experiment::{bench, dataset, krige};
    match cli.command {
        Command::Krige { input, output } => krige::run(&input, &output)?,
        Command::Dataset { what } => match what {
            DatasetCommand::Build { config, out } => say!("{}", dataset::build(&config, &out)?),
            DatasetCommand::Show {
                dataset,
                instance,
                png,
            } => say_all(&dataset::show(&dataset, instance, png.as_deref())?),
            DatasetCommand::Synth { config, out } => say!("{}", dataset::synth(&config, &out)?),
        },
        Command::Eval {
            merge: Some(EvalCommand::Merge { out, shards }),
            ..
        } => eval::merge(&shards, &out)?,
        Command::Eval {
            config: Some(config),
            out,
            shard,
            merge: None,
        } => match shard {
            Some(shard) => eval::run_shard(&config, shard, out.as_deref())?,
            None => eval::run(&config, out.as_deref())?,
        },
        Command::Eval { config: None, .. } => {
            anyhow::bail!(ipp_experiment::ExperimentError::Input(
                "ipp eval: --config is required".into()
            ))
        }
        Command::Sweep {
            what: Some(SweepCommand::Report { dir, test }),
            ..
        } => sweep::report(&dir, test)?,
        Command::Sweep {
            what: Some(SweepCommand::Point { config, out, index }),
            ..
        } => sweep::point(&config, out.as_deref(), index)?,
        Command::Sweep {
            config: Some(config),
            out,
            engine,
            jobs,
            dry_run,
            what: None,
        } => sweep::run(
            &config,
            out.as_deref(),
            engine == Engine::Slurm,
            jobs.unwrap_or(1),
            dry_run,
        )?,
        Command::Sweep { config: None, .. } => {
            anyhow::bail!(ipp_experiment::ExperimentError::Input(
                "ipp sweep: --config is required".into()
            ))
        }
        Command::Compare { a, b } => say_all(&ipp_experiment::compare::run(&a, &b)?),
        Command::Frontiers {
            sides,
            methods,
            out,
        } => {
            let methods = if methods.is_empty() {
                vec!["LS-2".to_string(), "Design".to_string()]
            } else {
                methods
            };
            say_all(&ipp_experiment::frontiers::run(&sides, &methods, &out)?)
        }
        Command::Train {
            config,
            resume,
            out,
            until,
            check,
            plot,
        } => match (plot, config.as_deref()) {
            (Some(dir), _) => {
                let p = ipp_experiment::train::plot_learning_curve(&dir)?;
                say!("{}", p.display());
            }
            (None, Some(c)) if check => say!("{}", ipp_experiment::train::check(c)?.line()),
            (None, _) => train::run(config.as_deref(), resume.as_deref(), out.as_deref(), until)?,
        },
        Command::Bench {
            what:
                BenchCommand::Dqn {
                    dataset,
                    env_steps,
                    train_steps,
                    backend,
                },
        } => say_all(&bench::dqn(&dataset, env_steps, train_steps, backend)?),
        Command::Bench {
            what: BenchCommand::RewardAblation { dataset, runs },
        } => say_all(&bench::reward_ablation(&dataset, runs)?),
        Command::Bench {
            what:
                BenchCommand::Belief {
                    dataset,
                    split,
                    components,
                    designs,
                    all_random,
                    seed,
                },
        } => say_all(&bench::belief(
            &dataset,
            split.as_deref(),
            components,
            designs,
            all_random,
            seed,
        )?),
        Command::Bench {
            what:
                BenchCommand::Design {
                    dataset,
                    split,
                    storage,
                    reps,
                },
        } => {
            for d in &dataset {
                say_all(&bench::design(
                    d,
                    split.as_deref(),
                    storage.as_deref(),
                    reps,
                )?);
            }
        }
        Command::Bench {
            what:
                BenchCommand::Episode {
                    dataset,
                    field,
                    reps,
                },
        } => say_all(&bench::episode(&dataset, field, reps)?),
        Command::Bench {
            what:
                BenchCommand::Krige {
                    points,
                    neighbors,
                    grid,
                    threads,
                    scattered,
                    reps,
                    seed,
                    save_points,
                },
        } => {
            let b = bench::KrigeBench {
                points,
                neighbors,
                reps,
                seed,
                grid,
                threads,
                scattered,
            };
            say_all(&bench::krige(&b, save_points.as_deref())?)
        }
    }
    Ok(())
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
            let input = e
                .downcast_ref::<ipp_experiment::ExperimentError>()
                .filter(|x| x.is_input());
            if let Some(input) = input {
                eprintln!("error: {}", ipp_experiment::printable(&input.to_string()));
                ExitCode::from(2)
            } else {
                eprintln!("error: {}", ipp_experiment::printable(&chain(&e)));
                ExitCode::from(1)
            }
        }
    }
}

/// An error and its causes on one line, each cause added only where the
/// message before it does not already say it (library errors often end
/// with their source's text: "X: X" otherwise).
fn chain(e: &anyhow::Error) -> String {
    let mut msg = e.to_string();
    for cause in e.chain().skip(1) {
        let c = cause.to_string();
        if !msg.contains(&c) {
            msg = format!("{msg}: {c}");
        }
    }
    msg
}
