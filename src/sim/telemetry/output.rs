//! The output directory: CSV files streamed to temporary names, renamed into place with
//! `summary.json` only when the run succeeds.

use super::timeline::EVENTS_HEADER;
use std::fmt;
use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Header of `load.csv`: the load's own CG, orientation and their rates, the command in
/// force (`v_des` m/s, `phi` rad), the team's internal force `sum_i |u_i| - |sum_i u_i|`
/// and effort `sum_i |u_i|` (N; see `telemetry::internal_force`), the disagreement of the robots'
/// directions `max_ij |phi_i - phi_j|` (deg; 0 when every robot is told `phi`) and the
/// heading error of the load's velocity against `phi` (deg), and the measured internal force
/// `sum_i |F_i| - |sum_i F_i|` of the robots' grip forces over the step that ended at `t` (N,
/// from the physics: see `crate::sim::grasp`; `internal_force` is computed from the commands)
/// (SI units otherwise).
pub const LOAD_HEADER: &str = "t,x,y,theta,vx,vy,omega,v_des,phi,internal_force,effort,disagreement_deg,heading_error_deg,measured_internal_force";

/// A problem with the output directory or its files.
#[derive(Debug)]
pub struct OutputError {
    /// The path concerned.
    pub path: PathBuf,
    /// What was being done.
    pub action: &'static str,
    /// The operating system's reason.
    pub source: io::Error,
}

impl fmt::Display for OutputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: cannot {}: {}", self.path.display(), self.action, self.source)
    }
}

impl std::error::Error for OutputError {}

/// The file that marks each kind of result a folder can hold (the first one a kind writes
/// that no other does): a single run, trials, a sweep, a comparison.
const RESULT_KINDS: [(&str, &str); 5] = [
    ("a single run", "load.csv"),
    ("trials", "trials.csv"),
    ("a sweep", "sweep.csv"),
    ("a sweep", "sweep.json"),
    ("a comparison", "compare.csv"),
];

/// Refuses `dir` for a result of `kind` (`"a single run"`, `"trials"`, `"a sweep"`, `"a
/// comparison"`) when it holds another kind's marker file: the new result would mix with
/// that one (a run's `summary.json` over a trials summary). A folder with no marker (missing,
/// empty, or holding the user's own files, which are left alone) or with an earlier result of
/// the same kind is used: the new result replaces that one's files ([`earlier`]).
pub fn claim(dir: &Path, kind: &str) -> Result<(), OutputError> {
    for (other, file) in RESULT_KINDS {
        if other != kind && dir.join(file).exists() {
            return Err(OutputError {
                path: dir.to_path_buf(),
                action: "write into it",
                source: io::Error::other(format!(
                    "it holds the files of {other} ({file}); {kind} writes into a new folder, one without another result, or one of {kind}"
                )),
            });
        }
    }
    Ok(())
}

/// Creates `dir` and its missing parents; returns the topmost folder it created (`None`: it
/// existed), for [`remove_created`] to take away again when the run fails.
pub fn create_dir(dir: &Path) -> Result<Option<PathBuf>, OutputError> {
    let topmost =
        dir.ancestors().take_while(|a| !a.as_os_str().is_empty() && !a.exists()).last().map(Path::to_path_buf);
    fs::create_dir_all(dir).map_err(|source| OutputError {
        path: dir.to_path_buf(),
        action: "create directory",
        source,
    })?;
    Ok(topmost)
}

/// Removes the folders from `dir` up to `topmost` that a failed result created, if they are
/// empty (anything else put there stays).
pub fn remove_created(dir: &Path, topmost: Option<&Path>) {
    let Some(topmost) = topmost else { return };
    for a in dir.ancestors() {
        if fs::remove_dir(a).is_err() || a == topmost {
            break;
        }
    }
}

/// Whether `dir` holds an earlier result of `kind` (its marker file, see [`claim`]).
pub fn earlier(dir: &Path, kind: &str) -> bool {
    RESULT_KINDS.iter().any(|(k, file)| *k == kind && dir.join(file).is_file())
}

/// Removes the figures an earlier result of `kind` drew into `dir/figures/` (the new one draws
/// its own, or none), so that none of another run is left beside the new files: the files
/// `cotransport plot` writes there (`.png`, `.svg`), and the folder if that empties it. Only
/// when `dir` holds such a result ([`earlier`]): a folder of the user's own is left alone.
pub fn clear_figures(dir: &Path, kind: &str) -> Result<(), OutputError> {
    let figures = dir.join("figures");
    if !earlier(dir, kind) || !figures.is_dir() {
        return Ok(());
    }
    let fail = |path: PathBuf| move |source| OutputError { path, action: "remove a figure of the run before", source };
    for entry in fs::read_dir(&figures).map_err(fail(figures.clone()))?.flatten() {
        let path = entry.path();
        if path.is_file() && path.extension().is_some_and(|e| e == "png" || e == "svg") {
            fs::remove_file(&path).map_err(fail(path.clone()))?;
        }
    }
    let _ = fs::remove_dir(&figures);
    Ok(())
}

/// The folder of a run's checkpoint, under its output folder (`crate::run::checkpoint`).
pub const CHECKPOINT_DIR: &str = "checkpoint";

/// Removes the checkpoint of an earlier run from the run folder `dir`, if there is one.
pub fn remove_checkpoint(dir: &Path) -> Result<(), OutputError> {
    let folder = dir.join(CHECKPOINT_DIR);
    if !folder.is_dir() {
        // (None there, or `dir` is not a folder: creating it says why.)
        return Ok(());
    }
    match fs::remove_dir_all(&folder) {
        Err(e) if e.kind() != io::ErrorKind::NotFound => {
            Err(OutputError { path: folder, action: "remove the earlier checkpoint", source: e })
        }
        _ => Ok(()),
    }
}

/// Makes the folder's entries (files made or renamed in it) durable, as far as the system
/// lets a folder be synced.
fn sync_folder(dir: &Path) {
    if let Ok(d) = File::open(dir) {
        let _ = d.sync_all();
    }
}

struct Stream {
    temp: PathBuf,
    target: PathBuf,
    writer: BufWriter<File>,
}

impl Stream {
    fn create(dir: &Path, name: &str, header: &str) -> Result<Stream, OutputError> {
        let target = dir.join(name);
        let temp = dir.join(format!(".{name}.partial"));
        crate::lifecycle::register_partial(&temp);
        let file = File::create(&temp).map_err(|source| {
            crate::lifecycle::unregister_partial(&temp);
            OutputError { path: temp.clone(), action: "create file", source }
        })?;
        let mut writer = BufWriter::with_capacity(1 << 16, file);
        writeln!(writer, "{header}").map_err(|source| OutputError { path: temp.clone(), action: "write", source })?;
        Ok(Stream { temp, target, writer })
    }
}

/// The run's output directory while the run goes on.
pub struct OutputDir {
    dir: PathBuf,
    /// The topmost folder [`Self::create`] made (removed again, if empty, when the run fails).
    created: Option<PathBuf>,
    load: Stream,
    robots: Stream,
    events: Stream,
    contacts: Stream,
    error: Option<OutputError>,
    /// A checkpoint refers to the files ([`Self::sync`]): a commit that fails keeps them.
    kept: bool,
}

impl OutputDir {
    /// Creates the directory (and its parents) and the temporary CSV files; `robots_header`
    /// is the team's `robots.csv` header (`telemetry::robots_header`). A folder holding another
    /// kind of result (trials, a sweep, a comparison) is refused ([`claim`]); one of an
    /// earlier run is replaced when this one commits (its figures removed with it), and its
    /// checkpoint ([`CHECKPOINT_DIR`]) is removed now.
    pub fn create(dir: &Path, robots_header: &str) -> Result<OutputDir, OutputError> {
        claim(dir, "a single run")?;
        // An earlier run's checkpoint is not this run's: resumed, it would splice the two.
        remove_checkpoint(dir)?;
        let created = create_dir(dir)?;
        let made = Self::streams(dir, robots_header);
        if made.is_err() {
            remove_created(dir, created.as_deref());
        }
        let [load, robots, events, contacts] = made?;
        Ok(OutputDir { dir: dir.to_path_buf(), created, load, robots, events, contacts, error: None, kept: false })
    }

    fn streams(dir: &Path, robots_header: &str) -> Result<[Stream; 4], OutputError> {
        let load = Stream::create(dir, "load.csv", LOAD_HEADER)?;
        let mut made = vec![load];
        for (name, header) in [
            ("robots.csv", robots_header),
            ("events.csv", EVENTS_HEADER),
            ("contacts.csv", crate::sim::arena::CONTACTS_HEADER),
        ] {
            match Stream::create(dir, name, header) {
                Ok(s) => made.push(s),
                Err(e) => {
                    for s in &made {
                        let _ = fs::remove_file(&s.temp);
                        crate::lifecycle::unregister_partial(&s.temp);
                    }
                    return Err(e);
                }
            }
        }
        let contacts = made.pop().expect("four streams");
        let events = made.pop().expect("four streams");
        let robots = made.pop().expect("four streams");
        let load = made.pop().expect("four streams");
        Ok([load, robots, events, contacts])
    }

    fn write_with(
        stream: &mut Stream,
        error: &mut Option<OutputError>,
        f: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
    ) {
        if error.is_some() {
            return;
        }
        if let Err(source) = f(&mut stream.writer) {
            *error = Some(OutputError { path: stream.temp.clone(), action: "write", source });
        }
    }

    /// Appends to `load.csv`; the first error is kept and reported by [`Self::commit`].
    pub fn write_load(&mut self, f: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>) {
        Self::write_with(&mut self.load, &mut self.error, f);
    }

    /// Appends to `robots.csv`; the first error is kept and reported by [`Self::commit`].
    pub fn write_robots(&mut self, f: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>) {
        Self::write_with(&mut self.robots, &mut self.error, f);
    }

    /// Appends to `contacts.csv`; the first error is kept and reported by [`Self::commit`].
    pub fn write_contacts(&mut self, f: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>) {
        Self::write_with(&mut self.contacts, &mut self.error, f);
    }

    /// Appends to `events.csv`; the first error is kept and reported by [`Self::commit`].
    pub fn write_events(&mut self, f: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>) {
        Self::write_with(&mut self.events, &mut self.error, f);
    }

    /// Flushes the CSV files, writes `summary.json`, and renames them all into place.
    pub fn commit(mut self, summary_json: &str) -> Result<(), OutputError> {
        let result = self.try_commit(summary_json);
        if result.is_err() && !self.kept {
            self.remove_temps();
        }
        result
    }

    fn try_commit(&mut self, summary_json: &str) -> Result<(), OutputError> {
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        // An earlier run's figures would sit beside this run's files as if they were its own.
        clear_figures(&self.dir, "a single run")?;
        for s in [&mut self.load, &mut self.robots, &mut self.events, &mut self.contacts] {
            s.writer.flush().map_err(|source| OutputError { path: s.temp.clone(), action: "write", source })?;
        }
        let summary_temp = self.dir.join(".summary.json.partial");
        crate::lifecycle::register_partial(&summary_temp);
        fs::write(&summary_temp, summary_json).map_err(|source| OutputError {
            path: summary_temp.clone(),
            action: "write",
            source,
        })?;
        let summary = (summary_temp, self.dir.join("summary.json"));
        for (from, to) in [
            (&self.load.temp, &self.load.target),
            (&self.robots.temp, &self.robots.target),
            (&self.events.temp, &self.events.target),
            (&self.contacts.temp, &self.contacts.target),
            (&summary.0, &summary.1),
        ] {
            fs::rename(from, to).map_err(|source| OutputError {
                path: to.clone(),
                action: "rename into place",
                source,
            })?;
            crate::lifecycle::unregister_partial(from);
        }
        Ok(())
    }

    /// Copies what has been recorded so far, with a summary, to `dest` (created if needed),
    /// each file written under a temporary name and renamed into place. The run goes on.
    pub fn snapshot(&mut self, dest: &Path, summary_json: &str) -> Result<(), OutputError> {
        if let Some(e) = &self.error {
            return Err(OutputError {
                path: e.path.clone(),
                action: e.action,
                source: io::Error::new(e.source.kind(), e.source.to_string()),
            });
        }
        fs::create_dir_all(dest).map_err(|source| OutputError {
            path: dest.to_path_buf(),
            action: "create directory",
            source,
        })?;
        for s in [&mut self.load, &mut self.robots, &mut self.events, &mut self.contacts] {
            s.writer.flush().map_err(|source| OutputError { path: s.temp.clone(), action: "write", source })?;
        }
        let copy = |from: Option<&Path>, name: &str| -> Result<(), OutputError> {
            let temp = dest.join(format!(".{name}.partial"));
            crate::lifecycle::register_partial(&temp);
            let written = match from {
                Some(from) => fs::copy(from, &temp).map(|_| ()),
                None => fs::write(&temp, summary_json),
            };
            written.map_err(|source| OutputError { path: temp.clone(), action: "write", source })?;
            let renamed = fs::rename(&temp, dest.join(name)).map_err(|source| OutputError {
                path: dest.join(name),
                action: "rename into place",
                source,
            });
            crate::lifecycle::unregister_partial(&temp);
            renamed
        };
        copy(Some(&self.load.temp), "load.csv")?;
        copy(Some(&self.robots.temp), "robots.csv")?;
        copy(Some(&self.events.temp), "events.csv")?;
        copy(Some(&self.contacts.temp), "contacts.csv")?;
        copy(None, "summary.json")
    }

    /// Flushes the four CSV files and syncs them (and the folder) to disk; their lengths,
    /// bytes, in the order `load.csv`, `robots.csv`, `events.csv`, `contacts.csv` (a
    /// checkpoint's). From then on the files outlive the process whatever ends it (a panic, a
    /// second signal): a checkpoint refers to them.
    pub fn sync(&mut self) -> Result<[u64; 4], OutputError> {
        if let Some(e) = &self.error {
            return Err(OutputError {
                path: e.path.clone(),
                action: e.action,
                source: io::Error::new(e.source.kind(), e.source.to_string()),
            });
        }
        let mut lengths = [0; 4];
        for (s, length) in
            [&mut self.load, &mut self.robots, &mut self.events, &mut self.contacts].into_iter().zip(&mut lengths)
        {
            let fail = |source| OutputError { path: s.temp.clone(), action: "write", source };
            s.writer.flush().map_err(fail)?;
            let file = s.writer.get_ref();
            file.sync_data().map_err(|source| OutputError { path: s.temp.clone(), action: "sync", source })?;
            *length =
                file.metadata().map_err(|source| OutputError { path: s.temp.clone(), action: "read", source })?.len();
            crate::lifecycle::unregister_partial(&s.temp);
        }
        sync_folder(&self.dir);
        self.kept = true;
        Ok(lengths)
    }

    /// The output of a run that goes on from a checkpoint: its four CSV files under `dir`
    /// (under their temporary names if the run was killed, else under their own), cut to
    /// `lengths` (what the checkpoint's step had written: rows after it are dropped) and
    /// appended to from there; an interrupted run's `summary.json` is removed (the run goes
    /// on). Nothing is changed when one of them is missing or shorter. The files are not
    /// registered as temporary: they belong to the checkpoint, whatever ends this process.
    pub fn resume(dir: &Path, lengths: [u64; 4]) -> Result<OutputDir, OutputError> {
        let names = ["load.csv", "robots.csv", "events.csv", "contacts.csv"];
        let mut found = Vec::new();
        for (name, length) in names.into_iter().zip(lengths) {
            let target = dir.join(name);
            let temp = dir.join(format!(".{name}.partial"));
            let from = if temp.is_file() { temp.clone() } else { target.clone() };
            let len = fs::metadata(&from)
                .map_err(|source| OutputError { path: from.clone(), action: "resume from", source })?
                .len();
            if len < length {
                return Err(OutputError {
                    path: from,
                    action: "resume from",
                    source: io::Error::other(format!(
                        "it holds {len} bytes, the checkpoint's step had written {length}"
                    )),
                });
            }
            found.push((from, temp, target, length));
        }
        let mut streams = Vec::new();
        for (from, temp, target, length) in found {
            if from != temp {
                fs::rename(&from, &temp).map_err(|source| OutputError {
                    path: temp.clone(),
                    action: "rename",
                    source,
                })?;
            }
            let file = fs::OpenOptions::new().write(true).open(&temp).map_err(|source| OutputError {
                path: temp.clone(),
                action: "open",
                source,
            })?;
            file.set_len(length).map_err(|source| OutputError { path: temp.clone(), action: "cut", source })?;
            let mut file = file;
            io::Seek::seek(&mut file, io::SeekFrom::End(0)).map_err(|source| OutputError {
                path: temp.clone(),
                action: "open",
                source,
            })?;
            streams.push(Stream { temp, target, writer: BufWriter::with_capacity(1 << 16, file) });
        }
        let summary = dir.join("summary.json");
        if summary.is_file() {
            fs::remove_file(&summary).map_err(|source| OutputError { path: summary, action: "remove", source })?;
        }
        sync_folder(dir);
        let contacts = streams.pop().expect("four streams");
        let events = streams.pop().expect("four streams");
        let robots = streams.pop().expect("four streams");
        let load = streams.pop().expect("four streams");
        Ok(OutputDir { dir: dir.to_path_buf(), created: None, load, robots, events, contacts, error: None, kept: true })
    }

    /// Removes the temporary files, and the folder if this run created it (the run failed).
    pub fn abort(self) {
        self.remove_temps();
    }

    fn remove_temps(&self) {
        for p in [
            &self.load.temp,
            &self.robots.temp,
            &self.events.temp,
            &self.contacts.temp,
            &self.dir.join(".summary.json.partial"),
        ] {
            let _ = fs::remove_file(p);
            crate::lifecycle::unregister_partial(p);
        }
        remove_created(&self.dir, self.created.as_deref());
    }
}
