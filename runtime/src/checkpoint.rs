//! Checkpoints: the whole state of a run in one versioned file
//! (`checkpoint.bin` in the run's folder), so that `tros resume` continues it
//! bit for bit, and [`StreamSink`], the run sink that streams the outputs and
//! writes the checkpoints. What a checkpoint holds: `docs/checkpoints.md`.
//!
//! File layout: the magic `TROSCKPT`, the format version as a little-endian
//! `u32`, then the [`Checkpoint`] in postcard (floats as their 8 bytes, so
//! every value comes back with the same bits).

use std::fmt;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::output::{RunWriter, WriterState};
use crate::record::Sample;
use crate::simulate::{DriverState, RunSink};

/// The file a checkpoint is written to, in the run's folder.
pub const CHECKPOINT_FILE: &str = "checkpoint.bin";
const MAGIC: &[u8; 8] = b"TROSCKPT";
/// Bumped whenever what a checkpoint holds changes.
pub const CHECKPOINT_VERSION: u32 = 2;

/// What a checkpoint must match to be resumed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckpointMeta {
    /// The tros version that wrote it (a resume needs the same build).
    pub tros_version: String,
    /// The spec file as given to `tros run`, and its fingerprint.
    pub spec_path: String,
    pub spec_hash: String,
    pub model: String,
    /// "compiled" or "interpreted".
    pub backend: String,
    pub n_coords: usize,
    pub n_dof: usize,
    /// The command line's run settings (solver overrides, output choices),
    /// as the CLI wrote them.
    pub args: String,
}

/// A run's whole state at the end of an accepted step.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Checkpoint {
    pub meta: CheckpointMeta,
    pub driver: DriverState,
    pub writer: WriterState,
}

/// Why a checkpoint cannot be read.
#[derive(Debug, Clone, PartialEq)]
pub enum CheckpointError {
    NotACheckpoint,
    Version { found: u32 },
    Corrupt(String),
    Io(String),
}

impl fmt::Display for CheckpointError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            CheckpointError::NotACheckpoint => write!(f, "not a tros checkpoint"),
            CheckpointError::Version { found } => write!(
                f,
                "checkpoint format {found}, but this build of tros reads format {CHECKPOINT_VERSION}: resume it with the tros that wrote it"
            ),
            CheckpointError::Corrupt(why) => write!(f, "the checkpoint is damaged: {why}"),
            CheckpointError::Io(why) => write!(f, "{why}"),
        }
    }
}

impl std::error::Error for CheckpointError {}

impl Checkpoint {
    pub fn encode(&self) -> Result<Vec<u8>, String> {
        let mut out = MAGIC.to_vec();
        out.extend_from_slice(&CHECKPOINT_VERSION.to_le_bytes());
        let body = postcard::to_stdvec(self).map_err(|e| e.to_string())?;
        out.extend_from_slice(&body);
        Ok(out)
    }

    pub fn decode(bytes: &[u8]) -> Result<Self, CheckpointError> {
        if bytes.len() < 12 || &bytes[..8] != MAGIC {
            return Err(CheckpointError::NotACheckpoint);
        }
        let found = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
        if found != CHECKPOINT_VERSION {
            return Err(CheckpointError::Version { found });
        }
        postcard::from_bytes(&bytes[12..]).map_err(|e| CheckpointError::Corrupt(e.to_string()))
    }

    /// Reads `dir/checkpoint.bin`.
    pub fn read(dir: &Path) -> Result<Self, CheckpointError> {
        let path = dir.join(CHECKPOINT_FILE);
        let bytes = std::fs::read(&path)
            .map_err(|e| CheckpointError::Io(format!("{}: {e}", path.display())))?;
        Checkpoint::decode(&bytes)
    }
}

/// The sink of a run written to disk as it goes: samples to a
/// [`RunWriter`], checkpoints (with `meta`) atomically into its folder.
pub struct StreamSink {
    pub writer: RunWriter,
    pub meta: CheckpointMeta,
    /// Checkpoints written.
    pub checkpoints: usize,
}

impl RunSink for StreamSink {
    fn sample(&mut self, s: &Sample) -> Result<(), String> {
        self.writer.sample(s).map_err(|e| e.to_string())
    }
    fn checkpoint(&mut self, driver: &DriverState) -> Result<(), String> {
        let writer = self.writer.checkpoint_state().map_err(|e| e.to_string())?;
        let c = Checkpoint {
            meta: self.meta.clone(),
            driver: driver.clone(),
            writer,
        };
        let bytes = c.encode()?;
        self.writer
            .write_file_atomically(CHECKPOINT_FILE, &bytes)
            .map_err(|e| e.to_string())?;
        self.checkpoints += 1;
        Ok(())
    }
}
