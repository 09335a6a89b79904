//! Checkpoints: weights, optimizer, counters and (optionally) the replay
//! buffer, written atomically.
//!
//! A run folder holds checkpoints `ckpt-<timesteps>/` and a file `latest`
//! naming the newest. A checkpoint is first written to a hidden temporary
//! folder, flushed and renamed into place ([`ipp_atomic::replace_dir`]),
//! and only then named in `latest` (itself written atomically); older
//! checkpoints are removed afterwards. A crash at any point leaves `latest` naming a complete
//! checkpoint. Each checkpoint holds `online.bpk` and `target.bpk`
//! (burnpack weights), `optim.bpk` (Adam's moments and step counts),
//! `state.json` (settings and counters) and, when asked, `replay.bin`.

use std::path::{Path, PathBuf};

use burn::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::DqnConfig;
use crate::error::DqnError;
use crate::net::QNetConfig;
use crate::replay::Replay;
use crate::train::Dqn;
use crate::weights::{file_err, load_module};

const FORMAT: u32 = 1;

#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct State {
    format: u32,
    net: QNetConfig,
    dqn: DqnConfig,
    timesteps: u64,
    episodes: u64,
    grad_steps: u64,
    replay: bool,
    /// The caller's state ([`CheckpointExtra::state`]); absent when none.
    #[serde(default, skip_serializing_if = "serde_json::Value::is_null")]
    extra: serde_json::Value,
}

/// What [`Dqn::resume`] found.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Resumed {
    /// The checkpoint folder read.
    pub checkpoint: PathBuf,
    /// Whether the replay buffer was restored (else it starts empty).
    pub replay_restored: bool,
    /// The caller's state saved with it ([`CheckpointExtra::state`];
    /// `Null` when none).
    pub extra: serde_json::Value,
}

/// What a caller stores in a checkpoint beside the agent: a JSON value
/// (kept in `state.json` as `extra`, given back by [`Dqn::resume`]) and
/// files copied into the checkpoint folder before it is renamed into
/// place, so they are part of the same atomic write.
#[derive(Clone, Debug, Default)]
pub struct CheckpointExtra {
    /// The caller's state (`Null`: none).
    pub state: serde_json::Value,
    /// Files to copy in, under their own names.
    pub files: Vec<PathBuf>,
}

impl Dqn {
    /// Writes a checkpoint into `run_dir` (created if missing) and returns
    /// its folder; with `with_replay` the replay buffer is saved too, so
    /// that [`Dqn::resume`] continues bit-identically. Earlier checkpoints
    /// in `run_dir` are removed once the new one is complete.
    pub fn save_checkpoint(&self, run_dir: &Path, with_replay: bool) -> Result<PathBuf, DqnError> {
        self.save_checkpoint_with(run_dir, with_replay, &CheckpointExtra::default())
    }

    /// [`Dqn::save_checkpoint`] with the caller's `extra` state and files.
    /// Stale temporary folders of killed runs are removed first.
    pub fn save_checkpoint_with(
        &self,
        run_dir: &Path,
        with_replay: bool,
        extra: &CheckpointExtra,
    ) -> Result<PathBuf, DqnError> {
        std::fs::create_dir_all(run_dir).map_err(|e| file_err(run_dir, e))?;
        ipp_atomic::remove_stale(run_dir).map_err(|e| file_err(&e.path, e.source))?;
        let name = format!("ckpt-{:012}", self.timesteps);
        let dir = run_dir.join(&name);
        let tmp = ipp_atomic::tmp_dir(&dir).map_err(|e| file_err(&e.path, e.source))?;
        let written = self.fill_checkpoint(&tmp, with_replay, extra);
        if written.is_err() {
            let _ = std::fs::remove_dir_all(&tmp);
        }
        written?;
        ipp_atomic::replace_dir(&tmp, &dir).map_err(|e| file_err(&e.path, e.source))?;
        ipp_atomic::write(&run_dir.join("latest"), format!("{name}\n").as_bytes())
            .map_err(|e| file_err(&e.path, e.source))?;
        // Older checkpoints go only after `latest` names the new one.
        if let Ok(entries) = std::fs::read_dir(run_dir) {
            for e in entries.flatten() {
                let n = e.file_name().to_string_lossy().into_owned();
                if n.starts_with("ckpt-") && n != name && e.path().is_dir() {
                    let _ = std::fs::remove_dir_all(e.path());
                }
            }
        }
        Ok(dir)
    }

    /// Writes the checkpoint's files into the (temporary) folder `tmp`.
    fn fill_checkpoint(
        &self,
        tmp: &Path,
        with_replay: bool,
        extra: &CheckpointExtra,
    ) -> Result<(), DqnError> {
        self.online
            .valid()
            .save_file(tmp.join("online.bpk"))
            .map_err(|e| file_err(&tmp.join("online.bpk"), e.to_string()))?;
        self.target
            .clone()
            .save_file(tmp.join("target.bpk"))
            .map_err(|e| file_err(&tmp.join("target.bpk"), e.to_string()))?;
        self.optim
            .save(tmp.join("optim.bpk"))
            .map_err(|e| file_err(&tmp.join("optim.bpk"), e.to_string()))?;
        if with_replay {
            let p = tmp.join("replay.bin");
            let f = std::fs::File::create(&p).map_err(|e| file_err(&p, e))?;
            let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
            self.replay
                .write_to(&mut w)
                .and_then(|()| std::io::Write::flush(&mut w))
                .map_err(|e| file_err(&p, e))?;
        }
        for f in &extra.files {
            let Some(n) = f.file_name() else {
                return Err(file_err(f, "expected a file name"));
            };
            std::fs::copy(f, tmp.join(n)).map_err(|e| file_err(f, e))?;
        }
        let state = State {
            format: FORMAT,
            net: self.net.clone(),
            dqn: self.cfg.clone(),
            timesteps: self.timesteps,
            episodes: self.episodes,
            grad_steps: self.grad_steps,
            replay: with_replay,
            extra: extra.state.clone(),
        };
        let json = serde_json::to_vec_pretty(&state).map_err(|e| file_err(tmp, e))?;
        std::fs::write(tmp.join("state.json"), json)
            .map_err(|e| file_err(&tmp.join("state.json"), e))
    }

    /// The agent of the newest checkpoint in `run_dir`, on `device`. Without
    /// a saved replay buffer it starts with an empty one
    /// ([`Resumed::replay_restored`] says which).
    pub fn resume(run_dir: &Path, device: Device) -> Result<(Dqn, Resumed), DqnError> {
        let latest = run_dir.join("latest");
        let name = std::fs::read_to_string(&latest)
            .map_err(|e| file_err(&latest, format!("no checkpoint to resume ({e})")))?;
        let name = name.trim();
        let well_formed = name
            .strip_prefix("ckpt-")
            .is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()));
        if !well_formed {
            return Err(file_err(
                &latest,
                "expected the name of a checkpoint folder",
            ));
        }
        let dir = run_dir.join(name);
        let sp = dir.join("state.json");
        let text = std::fs::read_to_string(&sp).map_err(|e| file_err(&sp, e))?;
        // serde's messages quote the file's keys: control characters in
        // them would break the one-line error.
        let state: State = serde_json::from_str(&text)
            .map_err(|e| file_err(&sp, e.to_string().replace(char::is_control, " ")))?;
        if state.format != FORMAT {
            return Err(file_err(
                &sp,
                format!("format {}: expected {FORMAT}", state.format),
            ));
        }
        let dqn = state
            .dqn
            .clone()
            .check()
            .map_err(|e| file_err(&sp, e.to_string()))?;
        let mut agent = Dqn::new(state.net.clone(), dqn, device);
        agent.online = load_module(&state.net, &agent.ad, &dir.join("online.bpk"))?;
        agent.target = load_module(&state.net, &agent.device, &dir.join("target.bpk"))?;
        let op = dir.join("optim.bpk");
        if !op.is_file() {
            return Err(file_err(&op, "no such optimizer file"));
        }
        agent.optim = agent
            .optim
            .load(&op)
            .map_err(|e| file_err(&op, e.to_string()))?;
        let rp = dir.join("replay.bin");
        let replay_restored = state.replay && rp.is_file();
        if replay_restored {
            let f = std::fs::File::open(&rp).map_err(|e| file_err(&rp, e))?;
            let mut r = std::io::BufReader::with_capacity(1 << 20, f);
            agent.replay = Replay::read_from(&mut r).map_err(|e| file_err(&rp, e))?;
        } else if state.replay {
            return Err(file_err(
                &rp,
                "state.json says the replay buffer was saved; missing",
            ));
        }
        agent.timesteps = state.timesteps;
        agent.episodes = state.episodes;
        agent.grad_steps = state.grad_steps;
        Ok((
            agent,
            Resumed {
                checkpoint: dir,
                replay_restored,
                extra: state.extra,
            },
        ))
    }
}
