//! `ipp eval --config C [--out DIR]`: the plan of `ipp-experiment` with a
//! progress bar.

use std::path::Path;

use ipp_experiment::eval::{EvalPlan, Shard};

/// A progress bar of `len` steps with `template`'s counter.
pub fn bar(len: u64, prefix: &'static str, template: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template(template)
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar.set_prefix(prefix);
    bar
}

/// Runs `ipp eval`.
pub fn run(config: &Path, out: Option<&Path>) -> anyhow::Result<()> {
    let plan = EvalPlan::load(config)?;
    let out = out.map_or_else(|| EvalPlan::default_out(config), Path::to_path_buf);
    let _lock = EvalPlan::lock_output(&out)?;
    let total = plan.episodes();
    let bar = bar(
        total as u64,
        "ipp eval",
        "{prefix} [{bar:40}] {pos}/{len} episodes ({elapsed}, eta {eta})",
    );
    let t0 = std::time::Instant::now();
    let evaluation = plan.run(&|| bar.inc(1))?;
    bar.finish_and_clear();
    let wall = t0.elapsed().as_secs_f64();
    evaluation.write(&out)?;
    say!(
        "{}",
        std::fs::read_to_string(out.join("summary.md")).unwrap_or_default()
    );
    say!(
        "{total} episodes in {wall:.2} s on {} threads; results in {}",
        rayon::current_num_threads(),
        out.display()
    );
    Ok(())
}

/// Runs `ipp eval --shard K/N`.
pub fn run_shard(config: &Path, shard: Shard, out: Option<&Path>) -> anyhow::Result<()> {
    let plan = EvalPlan::load(config)?;
    let out = out.map_or_else(
        || {
            let d = EvalPlan::default_out(config);
            d.with_file_name(format!(
                "{}.shard-{}-of-{}",
                d.file_name()
                    .map(|n| n.to_string_lossy())
                    .unwrap_or_default(),
                shard.index,
                shard.count
            ))
        },
        Path::to_path_buf,
    );
    let total = plan.shard_episodes(shard);
    let bar = bar(
        total as u64,
        "ipp eval",
        "{prefix} [{bar:40}] {pos}/{len} episodes ({elapsed}, eta {eta})",
    );
    let t0 = std::time::Instant::now();
    plan.run_shard(shard, &out, &|| bar.inc(1))?;
    bar.finish_and_clear();
    say!(
        "shard {shard}: {total} episodes in {:.2} s; {}",
        t0.elapsed().as_secs_f64(),
        out.join(ipp_experiment::eval::SHARD_FILE).display()
    );
    Ok(())
}

/// Runs `ipp eval merge`.
pub fn merge(shards: &[std::path::PathBuf], out: &Path) -> anyhow::Result<()> {
    let (plan, first) = ipp_experiment::eval::read_shards(shards)?;
    let _lock = EvalPlan::lock_output(out)?;
    let bar = bar(
        plan.merge_episodes() as u64,
        "ipp eval merge",
        "{prefix} [{bar:40}] {pos}/{len} episodes ({elapsed}, eta {eta})",
    );
    let evaluation = plan.merged(first, &|| bar.inc(1))?;
    bar.finish_and_clear();
    evaluation.write(out)?;
    say!(
        "{}",
        std::fs::read_to_string(out.join("summary.md")).unwrap_or_default()
    );
    say!(
        "{} shards merged; results in {}",
        shards.len(),
        out.display()
    );
    Ok(())
}
