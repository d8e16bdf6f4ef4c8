//! Typed configuration, parsed once (style.md): one struct per TOML table,
//! `deny_unknown_fields`, validation after parsing, and every error naming the file, the key,
//! the line and the reason. Bad combinations are rejected, never silently repaired.

mod dir;
mod locate;
pub mod perception;
pub mod robot;
pub mod rt_loop;

use std::path::{Path, PathBuf};

use serde::de::DeserializeOwned;

pub use dir::{config_dir, config_dir_from, config_file, ConfigDirError, CONFIG_DIR_ENV, SYSTEM_CONFIG_DIR};
pub use perception::PerceptionConfig;
pub use robot::RobotConfig;
pub use rt_loop::RtLoopConfig;

/// A configuration file that cannot be used.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{}{}: {}{reason}", file.display(), line.map(|l| format!(":{l}")).unwrap_or_default(),
        key.as_ref().map(|k| format!("key `{k}`: ")).unwrap_or_default())]
pub struct ConfigError {
    /// The file.
    pub file: PathBuf,
    /// The dotted key (`limits.v_max_mps`), when one is to blame.
    pub key: Option<String>,
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// What is wrong.
    pub reason: String,
}

/// Problems found by [`Validate::validate`], each with its dotted key.
#[derive(Debug, Default)]
pub struct Problems {
    list: Vec<(String, String)>,
}

impl Problems {
    /// Records a problem with `key`.
    pub fn push(&mut self, key: impl Into<String>, reason: impl Into<String>) {
        self.list.push((key.into(), reason.into()));
    }

    /// `key` must be finite and > 0.
    pub fn positive(&mut self, key: &str, value: f64) {
        if !value.is_finite() {
            self.push(key, format!("must be a finite number, got {value}"));
        } else if value <= 0.0 {
            self.push(key, format!("must be > 0, got {value}"));
        }
    }

    /// `key` must be finite and ≥ 0.
    pub fn non_negative(&mut self, key: &str, value: f64) {
        if !value.is_finite() {
            self.push(key, format!("must be a finite number, got {value}"));
        } else if value < 0.0 {
            self.push(key, format!("must be ≥ 0, got {value}"));
        }
    }

    /// `key` must be finite.
    pub fn finite(&mut self, key: &str, value: f64) {
        if !value.is_finite() {
            self.push(key, format!("must be a finite number, got {value}"));
        }
    }

    /// `key` must lie in `[lo, hi]`.
    pub fn in_range(&mut self, key: &str, value: f64, lo: f64, hi: f64) {
        if !value.is_finite() {
            self.push(key, format!("must be a finite number, got {value}"));
        } else if !(lo..=hi).contains(&value) {
            self.push(key, format!("must be in [{lo}, {hi}], got {value}"));
        }
    }

    /// `path` (already resolved) must be an existing file.
    pub fn file_exists(&mut self, key: &str, path: &Path) {
        if !path.is_file() {
            self.push(key, format!("file `{}` does not exist", path.display()));
        }
    }

    /// True when nothing was recorded.
    pub fn is_empty(&self) -> bool {
        self.list.is_empty()
    }
}

/// Checks a parsed configuration for what types cannot say (ranges, consistency, files).
pub trait Validate {
    /// Records every problem; `base_dir` is the directory of the file, for relative paths.
    fn validate(&self, base_dir: &Path, problems: &mut Problems);
}

/// Reads, parses and validates a TOML file into `T`.
pub fn load<T: DeserializeOwned + Validate>(path: &Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError {
        file: path.to_path_buf(),
        key: None,
        line: None,
        reason: format!("cannot read: {e}"),
    })?;
    parse(path, &text)
}

/// Like [`load`], but problems of the keys in `ignored` do not count (perception's mapping mode:
/// a new room has no map yet, so `map.yaml` may name a file that does not exist).
pub fn load_ignoring<T: DeserializeOwned + Validate>(path: &Path, ignored: &[&str]) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|e| ConfigError { file: path.to_path_buf(), key: None, line: None, reason: format!("cannot read: {e}") })?;
    parse_ignoring(path, &text, ignored)
}

/// Parses and validates TOML `text` that came from `path` (used for messages and relative paths).
pub fn parse<T: DeserializeOwned + Validate>(path: &Path, text: &str) -> Result<T, ConfigError> {
    parse_ignoring(path, text, &[])
}

/// Like [`parse`], but problems of the keys in `ignored` do not count (see [`load_ignoring`]).
pub fn parse_ignoring<T: DeserializeOwned + Validate>(path: &Path, text: &str, ignored: &[&str]) -> Result<T, ConfigError> {
    let value: T = toml::from_str(text).map_err(|e| {
        let span = e.span();
        ConfigError {
            file: path.to_path_buf(),
            key: span.clone().and_then(|s| locate::key_at(text, s.start)),
            line: span.map(|s| locate::line_of_offset(text, s.start)),
            reason: e.message().trim().to_string(),
        }
    })?;
    let base_dir = path.parent().unwrap_or(Path::new("."));
    let mut problems = Problems::default();
    value.validate(base_dir, &mut problems);
    if let Some((key, reason)) = problems.list.into_iter().find(|(key, _)| !ignored.contains(&key.as_str())) {
        return Err(ConfigError {
            file: path.to_path_buf(),
            line: locate::line_of_key(text, &key),
            key: Some(key),
            reason,
        });
    }
    Ok(value)
}

/// Resolves a path from a config file: relative paths are relative to the file's directory.
pub fn resolve(base_dir: &Path, path: &Path) -> PathBuf {
    if path.is_absolute() {
        path.to_path_buf()
    } else {
        base_dir.join(path)
    }
}

/// The `configs/` directory of this source tree, for tests and examples only. Binaries never use
/// it (an installed binary must not read the build machine's source tree): they use
/// [`config_dir`].
pub fn repo_configs_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join("configs")
}
