//! Checkpoints: a run's saved state together with what the runner needs to continue it, so
//! that a long run stopped by a killed job, a full queue or a crash of the process resumes
//! where it was and writes the same rows it would have written without the stop. (After a
//! power loss the checkpoint file itself is whole, being synced before it replaces the old
//! one; CSV rows the system had not yet written out are then missing, and the resume refuses
//! the files by name rather than splice them.)
//!
//! Layout of `checkpoint.slosh` (little endian): magic `SLOSHCK1`, the length of a TOML
//! header (u64), the header ([`CheckpointMeta`]: the scene, the output index, the health so
//! far), then the bytes of [`Simulation::save_state`]. A checkpoint is written to a temporary
//! file and renamed over the old one, so a stop while writing leaves the previous one whole.

use crate::diagnostics::DiagnosticsSummary;
use crate::scene::Scene;
use crate::sim::Simulation;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Name of the checkpoint file in a run's output folder.
pub const FILE_NAME: &str = "checkpoint.slosh";
const MAGIC: &[u8; 8] = b"SLOSHCK1";

/// What the runner needs besides the simulation's state to continue a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// The slosh version that wrote the checkpoint.
    pub slosh_version: String,
    /// The scene (canonical TOML, overrides applied): a resume rebuilds it from this.
    pub scene_toml: String,
    /// The folder relative paths of the scene (motion tables) resolve against.
    pub base_dir: Option<PathBuf>,
    /// Simulated time of the state [s].
    pub t: f64,
    /// Index of the next output time (the runner's output counter).
    pub next_output: u64,
    /// The end time the run was going to [s]: a resume goes there unless told otherwise.
    pub end: f64,
    /// Wall-clock seconds the run had spent when the checkpoint was taken.
    pub wall_seconds: f64,
    /// The diagnostics' extremes over the output samples so far.
    pub health: DiagnosticsSummary,
}

/// A checkpoint: its header and the saved state.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    /// The runner's side.
    pub meta: CheckpointMeta,
    /// Bytes of [`Simulation::save_state`].
    pub state: Vec<u8>,
}

impl Checkpoint {
    /// Takes a checkpoint of `sim` as the runner sees it.
    pub fn capture(
        sim: &Simulation,
        next_output: u64,
        end: f64,
        wall_seconds: f64,
        health: DiagnosticsSummary,
    ) -> Checkpoint {
        Checkpoint {
            meta: CheckpointMeta {
                slosh_version: env!("CARGO_PKG_VERSION").into(),
                // Resolved: the checkpoint resumes with the settings it ran with, even under
                // other defaults.
                scene_toml: toml::to_string(&sim.scene().resolved()).unwrap_or_default(),
                // Absolute, so that a resume from another folder finds the motion tables.
                base_dir: sim
                    .scene()
                    .base_dir
                    .as_ref()
                    .map(|d| std::fs::canonicalize(d).unwrap_or_else(|_| d.clone())),
                t: sim.time(),
                next_output,
                end,
                wall_seconds,
                health,
            },
            state: sim.save_state(),
        }
    }

    /// The bytes of the checkpoint file.
    pub fn to_bytes(&self) -> Vec<u8> {
        let header = toml::to_string(&self.meta).unwrap_or_default();
        let mut out = Vec::with_capacity(16 + header.len() + self.state.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&(header.len() as u64).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(&self.state);
        out
    }

    /// Parses the bytes of a checkpoint file; the state itself is checked when it is restored.
    pub fn from_bytes(bytes: &[u8]) -> Result<Checkpoint, String> {
        if bytes.len() < 16 || &bytes[..8] != MAGIC {
            return Err("not a slosh checkpoint (bad magic)".into());
        }
        let len = u64::from_le_bytes(bytes[8..16].try_into().expect("8 bytes")) as usize;
        let header = bytes
            .get(16..16usize.saturating_add(len))
            .ok_or("truncated checkpoint header")?;
        let header = std::str::from_utf8(header).map_err(|_| "checkpoint header is not UTF-8")?;
        let meta: CheckpointMeta =
            toml::from_str(header).map_err(|e| format!("checkpoint header: {e}"))?;
        Ok(Checkpoint {
            meta,
            state: bytes[16 + len..].to_vec(),
        })
    }

    /// Writes the checkpoint to `path` through a temporary file and a rename.
    pub fn write(&self, path: &Path) -> Result<(), String> {
        use std::io::Write;
        let tmp = path.with_extension("slosh.tmp");
        let written = std::fs::File::create(&tmp).and_then(|mut f| {
            f.write_all(&self.to_bytes())?;
            // On disk before it replaces the old one: a rename of unsynced data can leave
            // an empty file after a power loss.
            f.sync_all()
        });
        written.map_err(|e| format!("cannot write {}: {e}", tmp.display()))?;
        std::fs::rename(&tmp, path)
            .map_err(|e| format!("cannot rename {} to {}: {e}", tmp.display(), path.display()))
    }

    /// Reads a checkpoint file.
    pub fn read(path: &Path) -> Result<Checkpoint, String> {
        let bytes =
            std::fs::read(path).map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        Checkpoint::from_bytes(&bytes).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// The scene the checkpoint was taken from.
    pub fn scene(&self) -> Result<Scene, String> {
        let mut scene = Scene::from_toml_str(&self.meta.scene_toml)
            .map_err(|e| format!("the checkpoint's scene: {e}"))?;
        scene.base_dir.clone_from(&self.meta.base_dir);
        Ok(scene)
    }

    /// A simulation of the checkpoint's scene (or of `scene`, which must be the same one),
    /// restored to the checkpoint's state.
    pub fn restore(&self, scene: Option<Scene>) -> Result<Simulation, String> {
        let scene = match scene {
            Some(s) => s,
            None => self.scene()?,
        };
        let mut sim = Simulation::new(scene).map_err(|e| e.to_string())?;
        sim.restore_state(&self.state).map_err(|e| match e {
            crate::SloshError::BadState(why) if why.contains("different scene") => format!(
                "the checkpoint was taken from another scene or with other overrides \
                 (--l0, --variant, --threads, --solver, --dt-max): {why}"
            ),
            e => format!("the checkpoint's state: {e}"),
        })?;
        Ok(sim)
    }
}

/// When the runner takes checkpoints: at an output time once `every` wall-clock seconds have
/// passed since the last one, and at the end of a run that finished.
#[derive(Debug, Clone)]
pub struct CheckpointPolicy {
    /// The checkpoint file.
    pub path: PathBuf,
    /// Wall-clock seconds between checkpoints (0: only at the end).
    pub every: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::BUNDLED;

    /// A resume without the scene file rebuilds the scene from the checkpoint's TOML: every
    /// bundled scene must come back equal (a preset's values are written out in full).
    #[test]
    fn every_bundled_scene_survives_the_checkpoint_header() {
        for (name, _) in BUNDLED {
            let scene = Scene::bundled(name).unwrap();
            let sim = Simulation::new(scene.clone()).unwrap();
            let ck = Checkpoint::capture(&sim, 3, 1.5, 2.0, DiagnosticsSummary::default());
            let back = Checkpoint::from_bytes(&ck.to_bytes()).unwrap();
            assert_eq!(back, ck, "{name}");
            assert_eq!(back.scene().unwrap(), scene.resolved(), "{name}");
            let restored = back.restore(None).unwrap();
            assert_eq!(restored.save_state(), ck.state, "{name}");
        }
    }

    #[test]
    fn damaged_checkpoints_are_refused() {
        let sim = Simulation::new(Scene::bundled("default").unwrap()).unwrap();
        let bytes =
            Checkpoint::capture(&sim, 1, 1.0, 0.0, DiagnosticsSummary::default()).to_bytes();
        assert!(Checkpoint::from_bytes(&bytes[..12])
            .unwrap_err()
            .contains("bad magic"));
        assert!(Checkpoint::from_bytes(&bytes[..40])
            .unwrap_err()
            .contains("truncated checkpoint header"));
        let short = Checkpoint::from_bytes(&bytes[..bytes.len() - 8]).unwrap();
        let err = short.restore(None).err().expect("a short state is refused");
        assert!(err.contains("payload is"), "{err}");
    }
}
