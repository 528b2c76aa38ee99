//! The run folder: choosing a fresh one, holding it as its only writer ([`FolderLock`]), and
//! writing its files ([`RunWriter`], in `folder/writer.rs`). What a2c writes in a run folder
//! is listed in its manifest ([`crate::files::manifest`]); `--overwrite` removes what it
//! lists and nothing else, and a folder without one is never taken for a run.

use crate::cluster;
use crate::error::{Error, Result};
use crate::files::manifest::{self, Holding};
use crate::report::tensorboard::TB_DIR;
use crate::run::checkpoint;
use std::fs::{File, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

mod writer;

pub use crate::files::manifest::LOCK_FILE;
pub use writer::RunWriter;

/// The files a run (or a `--seeds` summary) writes into its folder, in the order the end of a
/// run lists them.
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

/// The most bytes a lock file of a2c holds: a process id.
const LOCK_FILE_MOST: u64 = 20;

/// The only writer of a run folder: an advisory lock on its [`LOCK_FILE`], held until this
/// value is dropped. The operating system releases it when the process ends, however it
/// ends, so a killed run never blocks the next one. While it is held, what this process
/// writes into the folder is listed in the folder's manifest.
#[derive(Debug)]
pub struct FolderLock {
    /// Released before the lock (fields drop in order).
    _holding: Holding,
    file: File,
    path: PathBuf,
    /// Whether this lock made the file (so that giving up leaves nothing behind).
    created: bool,
    /// Whether releasing the lock removes the file (a folder this process did not use).
    remove_on_release: bool,
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        // A lock file names a process only while that process holds it.
        let _ = self.file.set_len(0);
        if self.remove_on_release {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

impl FolderLock {
    /// Takes the lock of the existing folder `dir`, or names the process that holds it. The
    /// lock file must be a regular file of a2c's: a symbolic link, a file with other names
    /// (hard links) or one holding anything but a process id is refused, never written.
    pub fn take(dir: &Path) -> Result<FolderLock> {
        let path = dir.join(LOCK_FILE);
        let (mut file, created) = open_lock_file(&path)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.rewind();
                let _ = file.read_to_string(&mut holder);
                let holder = match holder.trim().parse::<u32>() {
                    Ok(pid) => format!("process {pid}"),
                    Err(_) => "another process".into(),
                };
                return Err(Error::Argument(format!(
                    "{}: the folder is in use by {holder} (an a2c command writing it: `train`, `resume` or `walk-forward`); wait for it to end or choose another folder",
                    crate::text::path(dir)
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
        let holding = manifest::hold(dir)?;
        Ok(FolderLock {
            _holding: holding,
            file,
            path,
            created,
            remove_on_release: false,
        })
    }

    /// Removes what killed writers left half-written among a2c's files in the folder (no one
    /// else writes it now); see [`manifest::remove_stale_temporaries`].
    pub fn remove_stale_temporaries(&self) {
        if let Some(dir) = self.path.parent() {
            manifest::remove_stale_temporaries(dir);
        }
    }

    /// Releases the lock of a folder this process will not write after all, removing the
    /// lock file if taking the lock made it.
    fn give_up(mut self) {
        self.remove_on_release = self.created;
    }
}

/// Empties the lock files this process holds of its process id, for a process that may be
/// killed before it releases them (a rank of an MPI job whose peer died, which `mpirun` ends
/// with SIGKILL): no lock file then names a dead process. The locks themselves stay held.
pub fn forget_holder_ids() {
    for dir in manifest::held_folders() {
        if let Ok(file) = no_follow(File::options().write(true)).open(dir.join(LOCK_FILE)) {
            let _ = file.set_len(0);
        }
    }
}

/// `options` that open no symbolic link and do not block on a named pipe (where the system
/// allows saying so).
fn no_follow(options: &mut std::fs::OpenOptions) -> &mut std::fs::OpenOptions {
    #[cfg(unix)]
    {
        use std::os::unix::fs::OpenOptionsExt;
        options.custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK);
    }
    options
}

/// Opens (or makes) the lock file `path` without following a link, and whether it made it;
/// refuses what is not a lock file of a2c's.
fn open_lock_file(path: &Path) -> Result<(File, bool)> {
    let not_a_lock = |why: &str| {
        Error::bad_file(
            path,
            format!("{why}, so it is not a2c's lock file and is left as it is; remove it if no a2c command uses this folder"),
        )
    };
    let mut options = File::options();
    options.read(true).write(true).create_new(true);
    match options.open(path) {
        Ok(file) => return Ok((file, true)),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
        Err(e) => return Err(Error::io(path, e)),
    }
    if std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink()) {
        return Err(not_a_lock("is a symbolic link"));
    }
    // No link is followed even if one replaced the file since the check above.
    let opened = no_follow(File::options().read(true).write(true)).open(path);
    let mut file = opened.map_err(|e| match e.raw_os_error() {
        #[cfg(unix)]
        Some(libc::ELOOP) => not_a_lock("is a symbolic link"),
        _ => Error::io(path, e),
    })?;
    let metadata = file.metadata().map_err(|e| Error::io(path, e))?;
    if !metadata.is_file() {
        return Err(not_a_lock("is not a regular file"));
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if metadata.nlink() > 1 {
            return Err(not_a_lock("has other names (hard links)"));
        }
    }
    let mut text = String::new();
    let readable = (&mut file)
        .take(LOCK_FILE_MOST + 1)
        .read_to_string(&mut text)
        .is_ok();
    if !readable || metadata.len() > LOCK_FILE_MOST || !text.bytes().all(|b| b.is_ascii_digit()) {
        return Err(not_a_lock("holds something other than a process id"));
    }
    Ok((file, false))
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
/// (those its manifest lists) are removed; otherwise `runs/BASE`, or `runs/BASE-2`,
/// `runs/BASE-3`, ... if taken. A refused folder is left exactly as it was.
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
    let (dir, lock) = match requested {
        Some(dir) => {
            check_out_folder(dir)?;
            if !dir.is_dir() {
                std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
            }
            // A folder some process writes is refused as such; one that already has a lock
            // file gets nothing new by taking it.
            let lock = match std::fs::symlink_metadata(dir.join(LOCK_FILE)) {
                Ok(_) => Some(FolderLock::take(dir)?),
                Err(_) => None,
            };
            // Before anything is written in it.
            if let Err(e) = reusable(dir, overwrite) {
                if let Some(lock) = lock {
                    lock.give_up();
                }
                return Err(e);
            }
            (dir.to_path_buf(), lock)
        }
        None => (fresh_folder(Path::new("runs"), base)?, None),
    };
    let lock = match lock {
        Some(lock) => lock,
        None => FolderLock::take(&dir)?,
    };
    // Again under the lock, so two commands started together cannot both find it empty.
    let holds_a_run = match reusable(&dir, overwrite) {
        Ok(holds_a_run) => holds_a_run,
        Err(e) => {
            lock.give_up();
            return Err(e);
        }
    };
    if holds_a_run {
        lock.remove_stale_temporaries();
        manifest::remove_listed(&dir, &FolderLock::take)?;
    }
    Ok(RunFolder {
        dir,
        lock: Some(lock),
    })
}

/// Refuses an `--out` path that cannot be a folder: a file, or a link to nothing.
pub fn check_out_folder(dir: &Path) -> Result<()> {
    let shown = crate::text::path(dir);
    let link = std::fs::symlink_metadata(dir).is_ok_and(|m| m.file_type().is_symlink());
    if link && !dir.exists() {
        let target =
            std::fs::read_link(dir).map_or_else(|_| "?".into(), |t| t.display().to_string());
        return Err(Error::Argument(format!(
            "--out {shown}: is a symbolic link to {target}, which does not exist; create that folder or choose another"
        )));
    }
    if dir.exists() && !dir.is_dir() {
        return Err(Error::Argument(format!(
            "--out {shown}: is a file; choose a folder"
        )));
    }
    Ok(())
}

/// Whether the existing folder `dir` may become a run folder: empty (but for a lock), or,
/// with `overwrite`, holding a run of a2c's (its manifest says which files are its), which
/// the answer `true` says is to be removed.
fn reusable(dir: &Path, overwrite: bool) -> Result<bool> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let found: Vec<String> = entries
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|name| name != LOCK_FILE)
        .collect();
    if found.is_empty() {
        return Ok(false);
    }
    let shown = crate::text::path(dir);
    if manifest::read(dir)?.is_some() {
        return match overwrite {
            true => Ok(true),
            false => Err(Error::Argument(format!(
                "--out {shown}: it holds another run: choose a new folder, `a2c resume` it, or add --overwrite to replace it"
            ))),
        };
    }
    let written_by_a2c =
        is_checkpoint_folder(dir) || found.iter().any(|name| is_seed_folder(dir, name));
    let advice = match written_by_a2c {
        true => "it holds a run of an earlier version of a2c, which kept no list of the files it wrote, so --overwrite cannot tell them from yours: remove the folder yourself or choose a new one",
        false => "it is not an empty folder, and no run of a2c's; choose a new one",
    };
    Err(Error::Argument(format!("--out {shown}: {advice}")))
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

/// Whether `name` in `dir` is the `seedN` folder of a `--seeds` run (one with a checkpoint).
fn is_seed_folder(dir: &Path, name: &str) -> bool {
    name.strip_prefix("seed")
        .is_some_and(|n| !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit()))
        && is_checkpoint_folder(&dir.join(name))
}

/// Whether `dir` holds a checkpoint of a2c's (its `checkpoint.json` names one of a2c's
/// formats).
fn is_checkpoint_folder(dir: &Path) -> bool {
    checkpoint::format(dir).is_some_and(|format| format.starts_with("a2c-"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::files::write_atomic;

    /// The names in `dir`, sorted.
    fn names(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn an_occupied_out_folder_is_refused_and_left_as_it_was() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("x"), "x").unwrap();
        // A user's file that looks like a temporary of a process that has ended.
        std::fs::write(dir.path().join(".draft.tmp-backup.txt"), "mine").unwrap();
        std::fs::write(dir.path().join(".draft.tmp-999999999.txt"), "mine").unwrap();
        let e = create_run_folder(Some(dir.path()), "b", true).unwrap_err();
        assert!(e.is_bad_input() && e.to_string().contains("not an empty folder"));
        // No lock left behind, nothing swept.
        assert_eq!(
            names(dir.path()),
            [".draft.tmp-999999999.txt", ".draft.tmp-backup.txt", "x"]
        );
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
    fn a_lock_path_that_is_not_a2cs_lock_file_is_refused_and_never_written() {
        let dir = tempfile::tempdir().unwrap();
        let victim = dir.path().join("victim.txt");
        std::fs::write(&victim, "precious").unwrap();
        let run = dir.path().join("run");
        std::fs::create_dir(&run).unwrap();
        let lock = run.join(LOCK_FILE);
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(&victim, &lock).unwrap();
            let e = FolderLock::take(&run).unwrap_err().to_string();
            assert!(e.contains("is a symbolic link"), "{e}");
            // A link to nothing is not followed to create its target either.
            std::fs::remove_file(&lock).unwrap();
            let target = dir.path().join("made-by-a2c");
            std::os::unix::fs::symlink(&target, &lock).unwrap();
            assert!(FolderLock::take(&run).is_err());
            assert!(!target.exists());
            std::fs::remove_file(&lock).unwrap();
            // Another name of the same file (a hard link).
            std::fs::hard_link(&victim, &lock).unwrap();
            let e = FolderLock::take(&run).unwrap_err().to_string();
            assert!(e.contains("hard links"), "{e}");
            std::fs::remove_file(&lock).unwrap();
        }
        std::fs::write(&lock, "not a process id").unwrap();
        let e = FolderLock::take(&run).unwrap_err().to_string();
        assert!(e.contains("something other than a process id"), "{e}");
        std::fs::remove_file(&lock).unwrap();
        std::fs::create_dir(&lock).unwrap();
        assert!(FolderLock::take(&run).is_err());
        assert_eq!(std::fs::read_to_string(&victim).unwrap(), "precious");
    }

    #[test]
    fn a_folder_holding_a_config_toml_is_no_run_and_overwrite_leaves_it_alone() {
        let dir = tempfile::tempdir().unwrap();
        for name in ["config.toml", "scores.csv"] {
            std::fs::write(dir.path().join(name), "a user's").unwrap();
        }
        std::fs::create_dir_all(dir.path().join("tb")).unwrap();
        std::fs::write(dir.path().join("tb/notes.txt"), "a user's").unwrap();
        std::fs::create_dir(dir.path().join("seed3")).unwrap();
        std::fs::write(dir.path().join("seed3/config.toml"), "a user's").unwrap();
        let before = names(dir.path());
        let e = create_run_folder(Some(dir.path()), "b", true).unwrap_err();
        assert!(e.to_string().contains("no run of a2c's"), "{e}");
        assert_eq!(names(dir.path()), before);
        assert_eq!(names(&dir.path().join("tb")), ["notes.txt"]);
        assert_eq!(names(&dir.path().join("seed3")), ["config.toml"]);
    }

    #[test]
    fn overwrite_removes_what_a2c_wrote_and_keeps_what_it_did_not() {
        let dir = tempfile::tempdir().unwrap();
        {
            let folder = create_run_folder(Some(dir.path()), "b", false).unwrap();
            write_atomic(&dir.path().join("config.toml"), b"a2c's").unwrap();
            let kept = kept_checkpoint_dir(&folder.dir, 128);
            std::fs::create_dir_all(&kept).unwrap();
            write_atomic(&kept.join("checkpoint.json"), b"a2c's").unwrap();
            // A run of its own inside (a --seeds folder's seed).
            let seed = create_run_folder(Some(&dir.path().join("seed3")), "", false).unwrap();
            write_atomic(&seed.dir.join("scores.csv"), b"a2c's").unwrap();
        }
        // What a user added since.
        std::fs::write(dir.path().join("notes.txt"), "a user's").unwrap();
        std::fs::write(dir.path().join("checkpoints/notes.txt"), "a user's").unwrap();
        // A temporary of a killed writer beside one of a2c's files, and a user's lookalike.
        std::fs::write(dir.path().join(".config.tmp-999999999.toml"), "half").unwrap();
        std::fs::write(dir.path().join(".notes.tmp-999999999.txt"), "a user's").unwrap();
        let e = create_run_folder(Some(dir.path()), "b", false).unwrap_err();
        assert!(e.to_string().contains("--overwrite"), "{e}");
        create_run_folder(Some(dir.path()), "b", true).unwrap();
        assert_eq!(
            names(dir.path()),
            [
                ".a2c.lock",
                ".notes.tmp-999999999.txt",
                "checkpoints",
                "notes.txt"
            ]
        );
        assert_eq!(names(&dir.path().join("checkpoints")), ["notes.txt"]);
    }

    #[test]
    fn a_link_to_nothing_or_a_file_is_no_out_folder() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("file");
        std::fs::write(&file, "x").unwrap();
        let e = create_run_folder(Some(&file), "b", false).unwrap_err();
        assert!(e.to_string().ends_with("is a file; choose a folder"), "{e}");
        #[cfg(unix)]
        {
            let link = dir.path().join("link");
            std::os::unix::fs::symlink(dir.path().join("gone"), &link).unwrap();
            let e = create_run_folder(Some(&link), "b", false).unwrap_err();
            assert!(e.to_string().contains("which does not exist"), "{e}");
        }
    }
}
