//! Where every binary (`robot`, `perception`, `rt-loop`, `sim`) finds its configuration
//! directory. One rule, so that an installed binary never falls back to the build machine's
//! source tree: the command-line flag, else `$ROBOT_CONFIG_DIR`, else `./configs`, else
//! `/etc/robot` (README "Configuration directory").

use std::path::{Path, PathBuf};

/// The environment variable naming the configuration directory.
pub const CONFIG_DIR_ENV: &str = "ROBOT_CONFIG_DIR";

/// The system-wide directory of an installed robot (deploy/*.service read it).
pub const SYSTEM_CONFIG_DIR: &str = "/etc/robot";

/// No configuration directory was found; names every place that was looked at.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("no configuration directory: {}", .looked.join("; "))]
pub struct ConfigDirError {
    /// One entry per place looked at, with why it was not used.
    pub looked: Vec<String>,
}

/// Finds the configuration directory: `flag` (e.g. `--config-dir`) when given, else
/// `$ROBOT_CONFIG_DIR` when set, else `./configs` when it is a directory, else `/etc/robot`.
///
/// A directory named by the flag or the variable must exist: an explicit choice that is wrong is
/// an error, never silently replaced by another directory.
pub fn config_dir(flag: Option<&Path>) -> Result<PathBuf, ConfigDirError> {
    config_dir_from(flag, std::env::var_os(CONFIG_DIR_ENV).map(PathBuf::from), Path::new(SYSTEM_CONFIG_DIR))
}

/// [`config_dir`] with the environment and the system directory given (for tests).
pub fn config_dir_from(flag: Option<&Path>, env: Option<PathBuf>, system: &Path) -> Result<PathBuf, ConfigDirError> {
    let mut looked = Vec::new();
    let is_dir = |p: &Path| p.is_dir();
    match flag {
        Some(dir) if is_dir(dir) => return Ok(dir.to_path_buf()),
        Some(dir) => {
            looked.push(format!("the flag's {} is not a directory", dir.display()));
            return Err(ConfigDirError { looked });
        }
        None => {}
    }
    match env.filter(|e| !e.as_os_str().is_empty()) {
        Some(dir) if is_dir(&dir) => return Ok(dir),
        Some(dir) => {
            looked.push(format!("${CONFIG_DIR_ENV}={} is not a directory", dir.display()));
            return Err(ConfigDirError { looked });
        }
        None => looked.push(format!("no flag given and ${CONFIG_DIR_ENV} not set")),
    }
    let local = Path::new("configs");
    if is_dir(local) {
        return Ok(local.to_path_buf());
    }
    let cwd = std::env::current_dir().map(|d| d.join(local)).unwrap_or_else(|_| local.to_path_buf());
    looked.push(format!("./configs ({}) is not a directory", cwd.display()));
    if is_dir(system) {
        return Ok(system.to_path_buf());
    }
    looked.push(format!("{} is not a directory", system.display()));
    Err(ConfigDirError { looked })
}

/// The file `name` in the configuration directory: `file` when given (an explicit `--config`
/// style flag wins), else `name` in [`config_dir`]`(dir_flag)`.
pub fn config_file(file: Option<&Path>, dir_flag: Option<&Path>, name: &str) -> Result<PathBuf, ConfigDirError> {
    match file {
        Some(f) => Ok(f.to_path_buf()),
        None => Ok(config_dir(dir_flag)?.join(name)),
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn the_flag_wins_then_the_variable_and_a_wrong_explicit_choice_is_an_error() {
        let a = tempfile::tempdir().unwrap();
        let b = tempfile::tempdir().unwrap();
        let none = Path::new("/nonexistent/robot-etc");
        assert_eq!(config_dir_from(Some(a.path()), Some(b.path().into()), none).unwrap(), a.path());
        assert_eq!(config_dir_from(None, Some(b.path().into()), none).unwrap(), b.path());
        let e = config_dir_from(Some(Path::new("/nonexistent/flag")), Some(b.path().into()), none).unwrap_err();
        assert!(e.to_string().contains("/nonexistent/flag is not a directory"), "{e}");
        let e = config_dir_from(None, Some("/nonexistent/env".into()), none).unwrap_err();
        assert!(e.to_string().contains("$ROBOT_CONFIG_DIR=/nonexistent/env is not a directory"), "{e}");
    }

    #[test]
    fn without_flag_and_variable_the_system_dir_or_an_error_naming_every_place() {
        // The unit tests run in shared-types/, which has no ./configs.
        assert!(!Path::new("configs").exists());
        let etc = tempfile::tempdir().unwrap();
        assert_eq!(config_dir_from(None, None, etc.path()).unwrap(), etc.path());
        let e = config_dir_from(None, Some("".into()), Path::new("/nonexistent/robot-etc")).unwrap_err();
        let text = e.to_string();
        assert!(text.contains("$ROBOT_CONFIG_DIR not set"), "{text}");
        assert!(text.contains("./configs (") && text.contains("shared-types/configs) is not a directory"), "{text}");
        assert!(text.contains("/nonexistent/robot-etc is not a directory"), "{text}");
        assert_eq!(e.looked.len(), 3);
    }
}
