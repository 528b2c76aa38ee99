//! The run folder: choosing a fresh one, and the `config.toml` that describes its run.

use crate::config::Config;
use crate::error::{Error, Result};
use crate::files::write_atomic;
use std::path::{Path, PathBuf};

/// Creates a fresh run folder. With `requested`, that exact folder (which must be empty or
/// not exist yet); otherwise `runs/BASE`, or `runs/BASE-2`, `runs/BASE-3`, ... if taken.
pub fn create_run_folder(requested: Option<&Path>, base: &str) -> Result<PathBuf> {
    let dir = match requested {
        Some(dir) => {
            let taken = dir.is_file()
                || std::fs::read_dir(dir).is_ok_and(|mut entries| entries.next().is_some());
            if taken {
                return Err(Error::Argument(format!(
                    "--out {}: already exists and is not an empty folder; choose a new one",
                    dir.display()
                )));
            }
            dir.to_path_buf()
        }
        None => {
            let root = Path::new("runs");
            (1..)
                .map(|i| match i {
                    1 => root.join(base),
                    i => root.join(format!("{base}-{i}")),
                })
                .find(|p| !p.exists())
                .expect("some suffix is free")
        }
    };
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    Ok(dir)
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
        let e = create_run_folder(Some(dir.path()), "b").unwrap_err();
        assert!(e.is_bad_input() && e.to_string().contains("already exists"));
        let fresh = dir.path().join("new");
        assert_eq!(create_run_folder(Some(&fresh), "b").unwrap(), fresh);
    }
}
