//! The run folder: choosing a fresh one, holding it as its only writer ([`FolderLock`]), and
//! the `config.toml` that describes its run.

use crate::cluster;
use crate::config::Config;
use crate::error::{Error, Result};
use crate::files::{remove_stale_temporaries, write_atomic};
use crate::report::tensorboard::TB_DIR;
use std::fs::{File, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// The lock file of a run folder. It stays in the folder after the run: removing it would let
/// a process that opened it just before lock a file no one else sees.
pub const LOCK_FILE: &str = ".a2c.lock";

/// The files and folders a run (or a `--seeds` summary) writes into its folder; `--overwrite`
/// removes these and nothing else.
const RUN_FILES: &[&str] = &[
    "config.toml",
    "scores.csv",
    "evals.csv",
    "checkpoint.safetensors",
    "checkpoint.json",
    "best.safetensors",
    "best.json",
    "resume.safetensors",
    "learning_curve.png",
    "seeds.csv",
    "seeds.md",
    "seeds.png",
    // The walk-forward's record of the run it trained here.
    "walk_forward.json",
];

/// The sub-folder of a run folder holding its kept checkpoints (`keep_checkpoints`).
pub const KEPT_CHECKPOINTS: &str = "checkpoints";

/// The folder in which a run that keeps its checkpoints (`keep_checkpoints`) keeps the one of
/// step `steps`: `dir/checkpoints/step-NNNNNNNN` (eight digits, so that names sort by step).
pub fn kept_checkpoint_dir(dir: &Path, steps: u64) -> PathBuf {
    dir.join(KEPT_CHECKPOINTS).join(format!("step-{steps:08}"))
}

/// The files of [`RUN_FILES`] that `dir` holds, in that order, and its TensorBoard folder:
/// what a run there wrote.
pub fn files_in(dir: &Path) -> Vec<&'static str> {
    let mut files: Vec<&'static str> = RUN_FILES
        .iter()
        .copied()
        .filter(|name| dir.join(name).is_file())
        .collect();
    if dir.join(TB_DIR).is_dir() {
        files.push("tb/");
    }
    files
}

/// The only writer of a run folder: an advisory lock on its [`LOCK_FILE`], held until this
/// value is dropped. The operating system releases it when the process ends, however it
/// ends, so a killed run never blocks the next one.
#[derive(Debug)]
pub struct FolderLock {
    _file: File,
}

impl FolderLock {
    /// Takes the lock of the existing folder `dir`, or names the process that holds it.
    pub fn take(dir: &Path) -> Result<FolderLock> {
        let path = dir.join(LOCK_FILE);
        let mut file = File::options()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| Error::io(&path, e))?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let holder = match holder.trim().parse::<u32>() {
                    Ok(pid) => format!("process {pid}"),
                    Err(_) => "another process".into(),
                };
                return Err(Error::Argument(format!(
                    "{}: the run folder is in use by {holder} (an `a2c train` or `a2c resume` writing it); wait for it to end or choose another folder",
                    dir.display()
                )));
            }
            Err(TryLockError::Error(e)) => return Err(Error::io(&path, e)),
        }
        // The holder's process id, for the message above; the lock is what counts.
        let written = file
            .set_len(0)
            .and_then(|()| file.rewind())
            .and_then(|()| write!(file, "{}", std::process::id()))
            .and_then(|()| file.flush());
        written.map_err(|e| Error::io(&path, e))?;
        // Whatever a killed writer left half-written, no one is writing now.
        remove_stale_temporaries(dir);
        Ok(FolderLock { _file: file })
    }
}

/// A run folder and the lock that makes this process its only writer.
#[derive(Debug)]
pub struct RunFolder {
    /// The folder.
    pub dir: PathBuf,
    /// Held while the folder is written; `None` on the ranks of a data-parallel run other
    /// than 0, which write nothing.
    pub lock: Option<FolderLock>,
}

/// Creates a fresh run folder and takes its lock. With `requested`, that exact folder, which
/// must be empty or not exist yet, or, with `overwrite`, may hold an earlier run, whose files
/// are removed; otherwise `runs/BASE`, or `runs/BASE-2`, `runs/BASE-3`, ... if taken.
pub fn create_run_folder(
    requested: Option<&Path>,
    base: &str,
    overwrite: bool,
) -> Result<RunFolder> {
    if !cluster::for_training().is_root() {
        // Rank 0 makes and holds the folder.
        let dir = requested.map_or_else(|| Path::new("runs").join(base), Path::to_path_buf);
        return Ok(RunFolder { dir, lock: None });
    }
    let dir = match requested {
        Some(dir) if dir.is_file() => {
            return Err(Error::Argument(format!(
                "--out {}: is a file; choose a folder",
                dir.display()
            )))
        }
        Some(dir) => {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
            dir.to_path_buf()
        }
        None => fresh_folder(Path::new("runs"), base)?,
    };
    // Checked under the lock, so two commands started together cannot both find it empty.
    let lock = FolderLock::take(&dir)?;
    let others = |dir: &Path| -> Result<Vec<String>> {
        let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
        Ok(entries
            .filter_map(|e| e.ok())
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|name| name != LOCK_FILE)
            .collect())
    };
    let found = others(&dir)?;
    if !found.is_empty() {
        let holds_a_run = found
            .iter()
            .any(|n| n == "config.toml" || n == "seeds.csv" || is_seed_folder(&dir, n));
        if !(overwrite && holds_a_run) {
            let advice = if holds_a_run {
                "it holds another run: choose a new folder, `a2c resume` it, or add --overwrite to replace it"
            } else {
                "it is not an empty folder; choose a new one"
            };
            return Err(Error::Argument(format!(
                "--out {}: {advice}",
                dir.display()
            )));
        }
        remove_run_files(&dir, &found)?;
    }
    Ok(RunFolder {
        dir,
        lock: Some(lock),
    })
}

/// `root/BASE`, or `root/BASE-2`, `root/BASE-3`, ...: the first that this call creates (so
/// that two commands started together never pick the same one).
fn fresh_folder(root: &Path, base: &str) -> Result<PathBuf> {
    std::fs::create_dir_all(root).map_err(|e| Error::io(root, e))?;
    for i in 1.. {
        let dir = match i {
            1 => root.join(base),
            i => root.join(format!("{base}-{i}")),
        };
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(Error::io(&dir, e)),
        }
    }
    unreachable!("some suffix is free")
}

/// Whether `name` in `dir` is the `seedN` folder of a `--seeds` run (it holds a run).
fn is_seed_folder(dir: &Path, name: &str) -> bool {
    name.strip_prefix("seed")
        .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
        && dir.join(name).join("config.toml").is_file()
}

/// Removes, of the entries `found` in `dir`, the files a run writes (its TensorBoard folder and
/// kept checkpoints included) and the `seedN` folders of a `--seeds` run (each only once its lock is taken: none is being resumed).
fn remove_run_files(dir: &Path, found: &[String]) -> Result<()> {
    for name in found {
        let path = dir.join(name);
        let removed = if is_seed_folder(dir, name) {
            let _lock = FolderLock::take(&path)?;
            std::fs::remove_dir_all(&path)
        } else if (name == TB_DIR || name == KEPT_CHECKPOINTS) && path.is_dir() {
            std::fs::remove_dir_all(&path)
        } else if RUN_FILES.contains(&name.as_str()) {
            std::fs::remove_file(&path)
        } else {
            continue;
        };
        removed.map_err(|e| Error::io(&path, e))?;
    }
    Ok(())
}

/// Writes `config.toml` into the run folder `dir`, with a header saying how `a2c train GAME`
/// reads it back.
pub fn write_run_config(dir: &Path, config: &Config, game: &str) -> Result<()> {
    let header = format!(
        "# The full config of this run; `a2c train {game} --config config.toml` reads it back.\n"
    );
    write_atomic(
        &dir.join("config.toml"),
        format!("{header}{}", config.to_toml()).as_bytes(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_occupied_out_folder_is_refused() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("x"), "x").unwrap();
        let e = create_run_folder(Some(dir.path()), "b", true).unwrap_err();
        assert!(e.is_bad_input() && e.to_string().contains("not an empty folder"));
        let fresh = dir.path().join("new");
        assert_eq!(
            create_run_folder(Some(&fresh), "b", false).unwrap().dir,
            fresh
        );
    }

    #[test]
    fn a_second_writer_is_refused_with_the_holders_process_id() {
        let dir = tempfile::tempdir().unwrap();
        let first = create_run_folder(Some(dir.path()), "b", false).unwrap();
        let e = FolderLock::take(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains(&format!("process {}", std::process::id())),
            "{e}"
        );
        drop(first);
        // Released with its holder: a lock left by a process that ended never blocks.
        FolderLock::take(dir.path()).unwrap();
    }

    #[test]
    fn overwrite_replaces_an_earlier_run_and_keeps_other_files() {
        let dir = tempfile::tempdir().unwrap();
        for name in ["config.toml", "scores.csv", "notes.txt"] {
            std::fs::write(dir.path().join(name), "x").unwrap();
        }
        std::fs::create_dir(dir.path().join("seed3")).unwrap();
        std::fs::write(dir.path().join("seed3/config.toml"), "x").unwrap();
        let e = create_run_folder(Some(dir.path()), "b", false).unwrap_err();
        assert!(e.to_string().contains("--overwrite"), "{e}");
        create_run_folder(Some(dir.path()), "b", true).unwrap();
        let mut left: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        left.sort();
        assert_eq!(left, [LOCK_FILE, "notes.txt"]);
    }
}
