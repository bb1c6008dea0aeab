//! Checkpoints of a single run (`--checkpoint-every SECONDS`, `cotransport resume DIR`): the
//! file that lets a run killed or pre-empted go on where it stopped, bit for bit.
//!
//! `DIR/checkpoint/state.cbor` holds, after a header, the run's whole state
//! ([`crate::sim::snapshot`]), the lengths its four CSV files had at that step, the scene's
//! identity (its file and a hash of its text, the `--seed` and `--steps` it ran with), the
//! steps it was asked for, its period and the wall-clock time so far. A new checkpoint is
//! written to `DIR/checkpoint/.state.cbor.partial`, synced, and renamed over the old one (an
//! atomic replacement), after the CSV files have been flushed and synced: at every moment
//! the folder holds one whole checkpoint, and files at least as long as it says.
//!
//! The file: the line `cotransport checkpoint\n`, the format (`u32`, little-endian), the
//! build's identity (`u64`: a hash of the sources it was built from, so that a checkpoint
//! is never resumed by code that could step differently), the payload's length (`u64`) and
//! its FNV-1a hash (`u64`), then the payload (CBOR). A truncated, corrupted or foreign file,
//! another build's checkpoint and a changed scene file are each refused with one line.

use super::app::Simulation;
use crate::scene::Scene;
use crate::sim::snapshot::{ExperimentState, from_cbor, to_cbor};
use crate::sim::telemetry::{CHECKPOINT_DIR, OutputError};
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::fs;
use std::io::{self, Write};
use std::path::{Path, PathBuf};

/// The first bytes of a checkpoint file.
const MAGIC: &[u8] = b"cotransport checkpoint\n";

/// The version of the checkpoint's layout (its payload's, and the state's within it).
pub const FORMAT: u32 = 1;

/// The build's identity: a hash of the sources and lock file it was compiled from
/// (`build.rs`).
pub const BUILD: &str = env!("COTRANSPORT_BUILD_ID");

/// FNV-1a, 64 bits.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3))
}

/// The scene a run was started from, as a checkpoint names it.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct SceneSource {
    /// The scene file (absolute), or `None` for the embedded default scene.
    pub path: Option<PathBuf>,
    /// FNV-1a of the scene's text.
    pub hash: u64,
    /// The `--seed` the run was given, if any.
    pub seed: Option<u64>,
    /// The `--steps` the run was given, if any (the scene was validated for them).
    pub steps: Option<u64>,
}

impl SceneSource {
    /// The source of a run of the scene file `path` (the embedded default scene: `None`) with
    /// these options; its text hashed now.
    pub fn new(path: Option<&Path>, seed: Option<u64>, steps: Option<u64>) -> Result<SceneSource, String> {
        let (path, text) = match path {
            Some(p) => {
                let text = fs::read_to_string(p).map_err(|e| format!("{}: cannot read: {e}", p.display()))?;
                (Some(fs::canonicalize(p).map_err(|e| format!("{}: {e}", p.display()))?), text)
            }
            None => (None, crate::scene::DEFAULT_SCENE_RON.to_string()),
        };
        Ok(SceneSource { path, hash: fnv1a(text.as_bytes()), seed, steps })
    }
}

/// What a checkpoint file holds.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub struct Checkpoint {
    /// The scene and the options it ran with.
    pub scene: SceneSource,
    /// The steps the run was asked to reach, from the start.
    pub asked: u64,
    /// Steps between checkpoints.
    pub every: u64,
    /// `load.csv`, `robots.csv`, `events.csv`, `contacts.csv`: their lengths at this step, bytes.
    pub files: [u64; 4],
    /// Wall-clock time spent stepping up to this step, s.
    pub wall_s: f64,
    /// The experiment's state.
    pub state: ExperimentState,
}

/// Why a checkpoint cannot be resumed: one line, naming the file and the cause.
#[derive(Debug, Clone, PartialEq)]
pub struct CheckpointError(pub String);

impl std::fmt::Display for CheckpointError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for CheckpointError {}

/// The checkpoint file of the run in `dir`.
pub fn path(dir: &Path) -> PathBuf {
    dir.join(CHECKPOINT_DIR).join("state.cbor")
}

/// The build identity as a number (`BUILD` is its hex).
fn build_id() -> u64 {
    u64::from_str_radix(BUILD, 16).expect("build.rs writes 16 hex digits")
}

/// The file's bytes for `checkpoint`.
pub fn encode(checkpoint: &Checkpoint) -> Vec<u8> {
    seal(checkpoint)
}

/// The checkpoint in `bytes` (read from `file`, named in the errors).
pub fn decode(bytes: &[u8], file: &Path) -> Result<Checkpoint, CheckpointError> {
    unseal(bytes, &file.display().to_string())
}

/// `value` (a checkpoint, or a Python simulation's snapshot) behind the header: the magic
/// line, the format, the build's identity, the payload's length and checksum.
pub fn seal<T: Serialize>(value: &T) -> Vec<u8> {
    let payload = to_cbor(value);
    let mut bytes = Vec::with_capacity(payload.len() + 64);
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&FORMAT.to_le_bytes());
    bytes.extend_from_slice(&build_id().to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&fnv1a(&payload).to_le_bytes());
    bytes.extend_from_slice(&payload);
    bytes
}

/// The value [`seal`] sealed in `bytes`, every part of the header checked; `name` (a file)
/// begins each error.
pub fn unseal<T: DeserializeOwned>(bytes: &[u8], name: &str) -> Result<T, CheckpointError> {
    let fail = |why: String| CheckpointError(format!("{name}: {why}"));
    let header = MAGIC.len() + 4 + 8 + 8 + 8;
    if bytes.len() < MAGIC.len() && MAGIC.starts_with(bytes) && !bytes.is_empty() {
        return Err(fail(format!("truncated: {} bytes, shorter than the header", bytes.len())));
    }
    if bytes.len() < MAGIC.len() || &bytes[..MAGIC.len()] != MAGIC {
        return Err(fail("not a cotransport checkpoint".into()));
    }
    if bytes.len() < header {
        return Err(fail(format!("truncated: {} bytes, shorter than the header", bytes.len())));
    }
    let word = |at: usize| u64::from_le_bytes(bytes[at..at + 8].try_into().expect("8 bytes"));
    let format = u32::from_le_bytes(bytes[MAGIC.len()..MAGIC.len() + 4].try_into().expect("4 bytes"));
    let build = word(MAGIC.len() + 4);
    let length = word(MAGIC.len() + 12);
    let hash = word(MAGIC.len() + 20);
    if format != FORMAT || build != build_id() {
        return Err(fail(format!(
            "written by another version of cotransport (checkpoint format {format}, build {build:016x}; this is format {FORMAT}, build {BUILD}): it cannot be resumed by this one"
        )));
    }
    let payload = &bytes[header..];
    if (payload.len() as u64) < length {
        return Err(fail(format!("truncated: {} of its {length} bytes of state", payload.len())));
    }
    if payload.len() as u64 != length || fnv1a(payload) != hash {
        return Err(fail("corrupt: its state does not match its checksum".into()));
    }
    from_cbor(payload, "its state").map_err(|e| fail(e.0))
}

/// Reads the checkpoint of the run in `dir`.
pub fn read(dir: &Path) -> Result<Checkpoint, CheckpointError> {
    let file = path(dir);
    let bytes = fs::read(&file).map_err(|e| {
        CheckpointError(if e.kind() == io::ErrorKind::NotFound {
            format!("{}: no checkpoint (was the run started with --checkpoint-every?)", file.display())
        } else {
            format!("{}: cannot read: {e}", file.display())
        })
    })?;
    decode(&bytes, &file)
}

/// Writes `bytes` as the checkpoint of the run in `dir`: to a temporary file, synced, renamed
/// over the old one, the folder synced.
pub fn write_file(dir: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let folder = dir.join(CHECKPOINT_DIR);
    let fail = |path: &Path, action: &'static str| {
        let path = path.to_path_buf();
        move |source| OutputError { path, action, source }
    };
    fs::create_dir_all(&folder).map_err(fail(&folder, "create directory"))?;
    let temp = folder.join(".state.cbor.partial");
    crate::lifecycle::register_partial(&temp);
    let written = (|| {
        let mut file = fs::File::create(&temp).map_err(fail(&temp, "create file"))?;
        file.write_all(bytes).map_err(fail(&temp, "write"))?;
        file.sync_all().map_err(fail(&temp, "sync"))?;
        fs::rename(&temp, path(dir)).map_err(fail(&path(dir), "rename into place"))?;
        // The rename itself is made durable by syncing the folder.
        if let Ok(d) = fs::File::open(&folder) {
            let _ = d.sync_all();
        }
        Ok(())
    })();
    if written.is_err() {
        let _ = fs::remove_file(&temp);
    }
    crate::lifecycle::unregister_partial(&temp);
    written
}

/// Removes an earlier run's checkpoint from `dir` (a new run starts there, or a failed one
/// leaves nothing to resume).
pub use crate::sim::telemetry::remove_checkpoint as remove;

/// Checkpoints a run into its output folder: [`Checkpointer::save`] after every `every` steps
/// and at an interrupt.
#[derive(Debug, Clone)]
pub struct Checkpointer {
    /// The run's output folder.
    pub dir: PathBuf,
    /// The scene and its options.
    pub scene: SceneSource,
    /// Steps between checkpoints.
    pub every: u64,
    /// The steps the run is asked to reach.
    pub asked: u64,
}

impl Checkpointer {
    /// Writes the checkpoint of `sim` at its step now; the checkpoint's size, bytes.
    pub fn save(&self, sim: &mut Simulation) -> Result<usize, OutputError> {
        let fail = |why: String| OutputError {
            path: path(&self.dir),
            action: "write the checkpoint",
            source: io::Error::other(why),
        };
        let files = sim.sync_output()?.ok_or_else(|| fail("the run records nothing".into()))?;
        let state = sim.state().map_err(|e| fail(e.0))?;
        let checkpoint = Checkpoint {
            scene: self.scene.clone(),
            asked: self.asked,
            every: self.every,
            files,
            wall_s: sim.wall_s(),
            state,
        };
        let bytes = encode(&checkpoint);
        write_file(&self.dir, &bytes)?;
        Ok(bytes.len())
    }
}

/// The scene `source` names, checked against its hash: the file read again (or the embedded
/// default scene), validated for its steps, given its seed.
pub fn scene_of(source: &SceneSource, steps: Option<u64>) -> Result<Scene, CheckpointError> {
    let (text, name) = match &source.path {
        Some(path) => (
            fs::read_to_string(path)
                .map_err(|e| CheckpointError(format!("{}: cannot read the checkpoint's scene: {e}", path.display())))?,
            path.display().to_string(),
        ),
        None => (crate::scene::DEFAULT_SCENE_RON.to_string(), crate::scene::DEFAULT_SCENE_NAME.to_string()),
    };
    if fnv1a(text.as_bytes()) != source.hash {
        return Err(CheckpointError(format!(
            "{name}: the scene file changed since the checkpoint was written: resuming would not go on from the same run"
        )));
    }
    let mut scene = match &source.path {
        Some(path) => Scene::load_for_steps(path, steps.or(source.steps)),
        None => Scene::from_ron_str_for_steps(&text, &name, steps.or(source.steps)),
    }
    .map_err(|e| CheckpointError(e.to_string()))?;
    if let Some(seed) = source.seed {
        scene.sim.seed = seed;
    }
    Ok(scene)
}
