//! Output committed as a whole, and nothing left behind when a run fails or is stopped.
//!
//! A subcommand writes its files into a [`Staging`] directory beside `--out` (so on its
//! filesystem) and [`Staging::commit`] replaces the output directory with it in one step. A
//! single file (`--csv FILE`) goes through [`write_atomically`]: a new temporary file
//! `.FILE.partial-PID` beside it (created exclusively: nothing that was there is touched),
//! renamed into place when complete. Both register their partial path here while they exist, so that a
//! signal ([`crate::interrupt`]) that cannot wait for the subcommand to unwind can still remove
//! them; a commit holds the registry for its renames, so a signal
//! never lands between them. Once a signal is pending, nothing is committed.

use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard, PoisonError};

use crate::interrupt;

/// A partial output: a staging directory or temporary file, and the outermost parent directory
/// its making created (removed again, while empty, with it).
#[derive(Debug, Clone, PartialEq, Eq)]
struct Partial {
    path: PathBuf,
    /// A directory (else a file).
    dir: bool,
    created: Option<PathBuf>,
}

impl Partial {
    /// Remove the path and, while they are empty, the parent directories its making created.
    /// A directory is removed again until it is gone (a file may be being created in it as
    /// the signal path removes it), at most 100 times.
    fn remove(&self) {
        if self.dir {
            for _ in 0..100 {
                match std::fs::remove_dir_all(&self.path) {
                    Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                        std::thread::sleep(std::time::Duration::from_millis(1));
                    }
                    _ => break,
                }
            }
        } else {
            let _ = std::fs::remove_file(&self.path);
        }
        if let Some(top) = &self.created {
            for d in self.path.parent().iter().flat_map(|p| p.ancestors()) {
                if std::fs::remove_dir(d).is_err() || d == top.as_path() {
                    break;
                }
            }
        }
    }
}

/// The partial outputs that exist now.
static PARTIAL: Mutex<Vec<Partial>> = Mutex::new(Vec::new());

fn registry() -> MutexGuard<'static, Vec<Partial>> {
    PARTIAL.lock().unwrap_or_else(PoisonError::into_inner)
}

fn register(p: Partial) {
    registry().push(p);
}

/// Forget `path` (it was committed) or remove it and forget it (`remove`).
fn release(path: &Path, remove: bool) {
    let mut reg = registry();
    if let Some(k) = reg.iter().position(|p| p.path == path) {
        let p = reg.swap_remove(k);
        if remove {
            p.remove();
        }
    }
}

/// Register `dir`, a scratch directory of this process (e.g. a PIL run's socket), for the signal
/// path to remove.
pub fn register_scratch(dir: &Path) {
    register(Partial {
        path: dir.to_path_buf(),
        dir: true,
        created: None,
    });
}

/// Remove the scratch directory `dir` and forget it.
pub fn release_scratch(dir: &Path) {
    release(dir, true);
}

/// Remove every partial output of this process, then run `then` with their number while still
/// holding the registry, so that nothing is committed or registered meanwhile (the signal path
/// exits the process in `then`).
pub fn remove_all_partial_then<T>(then: impl FnOnce(usize) -> T) -> T {
    let mut reg = registry();
    let n = reg.len();
    for p in reg.drain(..) {
        p.remove();
    }
    then(n)
}

/// The outermost of `dir`'s ancestors (itself included) that does not exist yet.
fn first_missing(dir: &Path) -> Option<PathBuf> {
    dir.ancestors()
        .take_while(|a| !a.as_os_str().is_empty() && !a.exists())
        .last()
        .map(Path::to_path_buf)
}

/// Refused once a signal asked the process to stop: the output is not committed.
fn not_interrupted(what: &Path) -> Result<(), String> {
    interrupt::check().map_err(|i| format!("{}: not written: {i}", what.display()))
}

/// Write the file `path` through `write`, which gets a new temporary file beside it
/// (`.NAME.partial-PID`, created here exclusively), and rename it into place when `write`
/// succeeded: a failure or a signal leaves no partial output, and two runs writing the same
/// file each commit a whole one (the last rename wins).
pub fn write_atomically(
    path: &Path,
    write: impl FnOnce(&Path) -> Result<(), String>,
) -> Result<(), String> {
    not_interrupted(path)?;
    let name = path.file_name().map_or_else(
        || Err(format!("{}: must name a file", path.display())),
        |n| Ok(n.to_string_lossy().into_owned()),
    )?;
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let tmp = parent.join(format!(".{name}.partial-{}", std::process::id()));
    let created = first_missing(parent);
    std::fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
    remove_stale(parent, &name, None);
    {
        let mut reg = registry();
        std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(|e| format!("{}: {e}", tmp.display()))?;
        reg.push(Partial {
            path: tmp.clone(),
            dir: false,
            created,
        });
    }
    let result = write(&tmp).and_then(|()| {
        let reg = registry();
        not_interrupted(path)?;
        let r = std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()));
        drop(reg);
        r
    });
    release(&tmp, result.is_err());
    result
}

/// A staging directory next to `out` (so on its filesystem) that replaces `out` as a whole on
/// [`Staging::commit`]: the old directory is renamed aside, the staging directory renamed in,
/// the old one deleted. Dropped uncommitted, it removes itself and any parent directory it
/// created. Staging directories of processes that no longer run (`.NAME.partial-PID`,
/// `.NAME.old-PID`, left by a killed run) are removed when a new one is made.
pub struct Staging {
    dir: PathBuf,
    out: PathBuf,
    old: PathBuf,
    files: Vec<String>,
    /// The outermost parent directory this staging created, removed if it is dropped
    /// uncommitted.
    created: Option<PathBuf>,
    committed: bool,
}

/// The names servo-sim writes into an output directory: one holding anything else is not
/// replaced.
fn is_output_name(name: &str) -> bool {
    name.ends_with(".png")
        || ((name.starts_with("worst-") || name.starts_with("fault-")) && name.ends_with(".toml"))
        || (name.starts_with("trace-case-") && name.ends_with(".csv"))
        || [
            "trace.csv",
            "summary.json",
            "tuned.toml",
            "tune.json",
            "identified.toml",
            "identify.json",
            "anticogging.toml",
            "anticogging.json",
            "motor.toml",
            "motor.json",
            "cases.csv",
            "sweep.toml",
            "run.json",
        ]
        .contains(&name)
}

/// Process `pid` runs (Linux: `/proc/PID`; elsewhere every process counts as running).
fn running(pid: u32) -> bool {
    !Path::new("/proc/self").exists() || Path::new(&format!("/proc/{pid}")).exists()
}

impl Staging {
    /// Create the staging directory next to `out`; refused, before any run, if `out` names no
    /// directory (`.`), is not a directory, holds anything servo-sim does not write, or is a
    /// mount point (another filesystem than its parent: no rename reaches it).
    pub fn new(out: &Path) -> Result<Self, String> {
        not_interrupted(out)?;
        let name = match out.file_name() {
            Some(n) => n.to_string_lossy().into_owned(),
            None => {
                return Err(format!(
                    "--out {}: must name a directory (its contents are replaced as a whole)",
                    out.display()
                ));
            }
        };
        let parent = out
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        if out.exists() {
            check_replaceable(out, parent)?;
        }
        let created = first_missing(parent);
        std::fs::create_dir_all(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
        remove_stale(parent, &name, Some(out));
        let pid = std::process::id();
        let dir = parent.join(format!(".{name}.partial-{pid}"));
        let _ = std::fs::remove_dir_all(&dir);
        let staging = Self {
            old: parent.join(format!(".{name}.old-{pid}")),
            dir,
            out: out.to_path_buf(),
            files: Vec::new(),
            created,
            committed: false,
        };
        register(Partial {
            path: staging.dir.clone(),
            dir: true,
            created: staging.created.clone(),
        });
        std::fs::create_dir(&staging.dir).map_err(|e| format!("{}: {e}", staging.dir.display()))?;
        Ok(staging)
    }

    /// Path of a staged file.
    pub fn path(&mut self, name: &str) -> PathBuf {
        self.files.push(name.to_string());
        self.dir.join(name)
    }

    /// Replace the output directory with the staged one; returns the files in it. Refused
    /// once a signal asked the process to stop ([`interrupt::pending`]).
    pub fn commit(mut self) -> Result<Vec<PathBuf>, String> {
        // held over the renames: a signal's cleanup waits for them
        let reg = registry();
        not_interrupted(&self.out)?;
        let had_old = self.out.exists();
        if had_old {
            let parent = self.old.parent().unwrap_or(Path::new("."));
            check_replaceable(&self.out, parent)?;
            std::fs::rename(&self.out, &self.old)
                .map_err(|e| format!("{}: {e}", self.out.display()))?;
        }
        if let Err(e) = std::fs::rename(&self.dir, &self.out) {
            if had_old {
                let _ = std::fs::rename(&self.old, &self.out);
            }
            return Err(format!("{}: {e}", self.out.display()));
        }
        self.committed = true;
        drop(reg);
        release(&self.dir, false);
        if had_old {
            let _ = std::fs::remove_dir_all(&self.old);
        }
        let mut files: Vec<PathBuf> = Vec::new();
        for f in &self.files {
            let p = self.out.join(f);
            if !files.contains(&p) {
                files.push(p);
            }
        }
        Ok(files)
    }
}

/// `out` (existing) may be replaced: a directory on `parent`'s filesystem holding only what
/// servo-sim writes.
fn check_replaceable(out: &Path, parent: &Path) -> Result<(), String> {
    let shown = out.display();
    let meta = std::fs::metadata(out).map_err(|e| format!("--out {shown}: {e}"))?;
    if !meta.is_dir() {
        return Err(format!("--out {shown}: exists and is not a directory"));
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        let p = std::fs::metadata(parent).map_err(|e| format!("{}: {e}", parent.display()))?;
        if p.dev() != meta.dev() {
            return Err(format!(
                "--out {shown}: is a mount point (another filesystem than its parent): the \
                 output is committed by renaming a directory beside it; give a directory inside it"
            ));
        }
    }
    for entry in std::fs::read_dir(out).map_err(|e| format!("--out {shown}: {e}"))? {
        let entry = entry.map_err(|e| format!("--out {shown}: {e}"))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let file = entry.file_type().is_ok_and(|t| t.is_file());
        if !(file && is_output_name(&name)) {
            return Err(format!(
                "--out {shown}: holds {name}, which servo-sim does not write: not replacing it \
                 (its contents are replaced as a whole)"
            ));
        }
    }
    Ok(())
}

/// Remove `.NAME.partial-PID` and `.NAME.old-PID` in `parent` whose process no longer runs. An
/// `.NAME.old-PID` is the previous output of a run killed between its two renames: with no
/// `out` (`Some` for a directory output) it is put back as `out` instead.
fn remove_stale(parent: &Path, name: &str, out: Option<&Path>) {
    let Ok(entries) = std::fs::read_dir(parent) else {
        return;
    };
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().into_owned();
        let stale = [".partial-", ".old-"].iter().find_map(|tag| {
            file.strip_prefix(&format!(".{name}{tag}"))
                .and_then(|p| p.parse::<u32>().ok())
                .map(|pid| (*tag, pid))
        });
        let Some((tag, pid)) = stale else {
            continue;
        };
        if pid == std::process::id() || running(pid) {
            continue;
        }
        let path = entry.path();
        if tag == ".old-"
            && let Some(out) = out
            && !out.exists()
            && std::fs::rename(&path, out).is_ok()
        {
            continue;
        }
        if entry.file_type().is_ok_and(|t| t.is_dir()) {
            let _ = std::fs::remove_dir_all(path);
        } else {
            let _ = std::fs::remove_file(path);
        }
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            release(&self.dir, true);
        }
    }
}
