//! Finding the binaries `robot run` starts: beside `robot` itself (cargo puts every binary of the
//! workspace in one target directory). Under `cargo run` (the README's `cargo robot run`), the
//! sibling binaries are built first, so one command builds and runs everything.

use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};

/// Builds the sibling binaries with the same cargo and profile when run by `cargo run`.
pub fn build_if_under_cargo() -> Result<()> {
    let (Ok(cargo), Ok(manifest_dir)) = (std::env::var("CARGO"), std::env::var("CARGO_MANIFEST_DIR")) else {
        return Ok(());
    };
    let release = std::env::current_exe()?.parent().and_then(|d| d.file_name()).is_some_and(|n| n == "release");
    let mut command = std::process::Command::new(cargo);
    // `--workspace --bins`, as the system tests build them: the same package set resolves the
    // same features, so neither build undoes the other's artefacts.
    command.current_dir(Path::new(&manifest_dir).join("..")).args(["build", "--quiet", "--workspace", "--bins"]);
    if release {
        command.arg("--release");
    }
    eprintln!("robot: building the binaries (sim, perception, rt-loop …){} …", if release { " (release)" } else { "" });
    let status = command.status().context("cannot run cargo to build the process binaries")?;
    if !status.success() {
        bail!("building the process binaries failed ({status})");
    }
    Ok(())
}

/// Path of a sibling binary; an error names what is missing and how to build it.
pub fn sibling(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot find the robot executable")?;
    let dir = exe.parent().context("robot executable has no directory")?;
    let path = dir.join(name);
    if !path.is_file() {
        bail!("{} not found beside robot; build it with `cargo build --release -p {name}`", path.display());
    }
    Ok(path)
}

/// The config directory by the one rule ([`shared_types::config::config_dir`]: the flag, else
/// `$ROBOT_CONFIG_DIR`, else `./configs`, else `/etc/robot`); the error names every place looked at.
pub fn configs_dir(flag: Option<&std::path::Path>) -> anyhow::Result<PathBuf> {
    Ok(shared_types::config::config_dir(flag)?)
}
