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
//! `state.json` (settings and counters) and, when asked, `replay.bin`,
//! and last `manifest.json`: the SHA-256 of every other file in it.
//! [`Dqn::resume`] verifies them all before it reads anything, so an edited
//! `state.json` or a damaged weights file is refused, never trained on.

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
        // On error the temporary folder goes when `tmp` is dropped.
        self.fill_checkpoint(&tmp, with_replay, extra)?;
        ipp_atomic::replace_dir(tmp, &dir).map_err(|e| file_err(&e.path, e.source))?;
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
            .map_err(|e| file_err(&tmp.join("state.json"), e))?;
        write_manifest(tmp)
    }

    /// The agent of the newest checkpoint in `run_dir`, on `device`. Without
    /// a saved replay buffer it starts with an empty one
    /// ([`Resumed::replay_restored`] says which).
    pub fn resume(run_dir: &Path, device: Device) -> Result<(Dqn, Resumed), DqnError> {
        let latest = run_dir.join("latest");
        let name = ipp_atomic::read_text(&latest, ipp_atomic::MAX_SMALL_FILE)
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
        verify_manifest(&dir)?;
        let sp = dir.join("state.json");
        let text =
            ipp_atomic::read_text(&sp, ipp_atomic::MAX_SMALL_FILE).map_err(|e| file_err(&sp, e))?;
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
        // The network's size is checked before it is built (a re-sealed
        // state could ask for any).
        state
            .net
            .check_shape()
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
            let f = ipp_atomic::open_regular(&rp, u64::MAX).map_err(|e| file_err(&rp, e))?;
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

/// The name of a checkpoint's manifest.
pub const MANIFEST: &str = "manifest.json";

/// A checkpoint's `manifest.json`: the SHA-256 (hex) of each of its files.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Manifest {
    format: u32,
    sha256: std::collections::BTreeMap<String, String>,
}

/// SHA-256 (lowercase hex) of the file at `path`, read in 1 MB blocks.
pub fn sha256_file(path: &Path) -> std::io::Result<String> {
    use sha2::Digest as _;
    use std::io::Read as _;
    // A regular file only: a FIFO or /dev/zero given as weights is refused
    // before it is read, never checksummed without end.
    let mut f = ipp_atomic::open_regular(path, u64::MAX)?;
    let mut h = sha2::Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    loop {
        let n = f.read(&mut buf)?;
        if n == 0 {
            break;
        }
        h.update(&buf[..n]);
    }
    Ok(h.finalize().iter().map(|b| format!("{b:02x}")).collect())
}

/// The regular files of a checkpoint folder but its manifest, by name.
fn checkpoint_files(dir: &Path) -> Result<Vec<String>, DqnError> {
    let mut names = Vec::new();
    for e in std::fs::read_dir(dir).map_err(|e| file_err(dir, e))? {
        let e = e.map_err(|e| file_err(dir, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        if name != MANIFEST
            && name != ipp_atomic::OWNER_FILE
            && e.file_type().is_ok_and(|t| t.is_file())
        {
            names.push(name);
        }
    }
    names.sort();
    Ok(names)
}

fn write_manifest(dir: &Path) -> Result<(), DqnError> {
    let mut sha256 = std::collections::BTreeMap::new();
    for name in checkpoint_files(dir)? {
        let p = dir.join(&name);
        sha256.insert(name, sha256_file(&p).map_err(|e| file_err(&p, e))?);
    }
    let m = Manifest { format: 1, sha256 };
    let p = dir.join(MANIFEST);
    let json = serde_json::to_vec_pretty(&m).map_err(|e| file_err(&p, e))?;
    std::fs::write(&p, json).map_err(|e| file_err(&p, e))
}

/// Checks every file of the checkpoint `dir` against its manifest: none
/// missing, none added, each with its SHA-256.
fn verify_manifest(dir: &Path) -> Result<(), DqnError> {
    let mp = dir.join(MANIFEST);
    let recover = "the checkpoint was edited or damaged after it was written; restore the file from a copy, or start the run again (ipp train --config C --out NEW_DIR)";
    let text = ipp_atomic::read_text(&mp, ipp_atomic::MAX_SMALL_FILE).map_err(|e| {
        file_err(
            &mp,
            format!("cannot read the checkpoint's manifest ({e}); {recover}"),
        )
    })?;
    let m: Manifest = serde_json::from_str(&text).map_err(|e| {
        file_err(
            &mp,
            format!(
                "{}; {recover}",
                e.to_string().replace(char::is_control, " ")
            ),
        )
    })?;
    if m.format != 1 {
        return Err(file_err(&mp, format!("format {}: expected 1", m.format)));
    }
    let present = checkpoint_files(dir)?;
    for name in &present {
        if !m.sha256.contains_key(name) {
            return Err(file_err(
                &dir.join(name),
                format!("not in the checkpoint's manifest; {recover}"),
            ));
        }
    }
    for (name, want) in &m.sha256 {
        let p = dir.join(name);
        if !present.contains(name) {
            return Err(file_err(
                &p,
                format!("missing (the manifest lists it); {recover}"),
            ));
        }
        let got = sha256_file(&p).map_err(|e| file_err(&p, e))?;
        if &got != want {
            return Err(file_err(
                &p,
                format!("SHA-256 {got} does not match the manifest's {want}; {recover}"),
            ));
        }
    }
    Ok(())
}
