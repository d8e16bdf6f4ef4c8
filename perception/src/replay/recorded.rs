//! What replay reads from a recording: its scans, fixes, operator commands and statuses, the
//! attached configs and map (see the module above for why each is needed).

use std::path::{Path, PathBuf};

use serde::Deserialize;
use shared_types::map::OccupancyGrid;
use shared_types::Pose2;

use super::ReplayError;

/// One `robot/scan` message: what the pipeline saw and what it gave.
#[derive(Debug, Clone, Deserialize)]
pub struct RecordedScan {
    /// Host time of the scan's first measured step, ns.
    pub scan_stamp: u64,
    /// Host time the scan was decoded, ns.
    pub decoded_stamp: u64,
    /// From decoded to picked up by the pipeline, ns.
    pub decode_ns: u64,
    /// The ICP guess used.
    pub guess_in_map: Pose2,
    /// The pose the scan was placed with (the fix when `localized`).
    pub pose_in_map: Pose2,
    /// First beam angle, rad.
    pub angle_min: f64,
    /// Beam spacing, rad.
    pub angle_increment: f64,
    /// Raw ranges, mm (as recordings before the compact scan format wrote them; newer ones are
    /// read from `ranges` and `range_codes`, see [`RecordedScan::raw_ranges`]).
    #[serde(default)]
    pub ranges_mm: Vec<u16>,
    /// Ranges, m (0 where the sensor sent an error code).
    #[serde(default)]
    pub ranges: Vec<f64>,
    /// The error codes: `[beam, code]`.
    #[serde(default)]
    pub range_codes: Vec<[u16; 2]>,
    /// A pose fix was published for this scan.
    pub localized: bool,
}

impl RecordedScan {
    /// Fills `ranges_mm` from `ranges` (mm × 0.001 written to round-trip, so × 1000 rounds back
    /// exactly) and `range_codes` when the recording has no `ranges_mm`.
    pub fn raw_ranges(mut self) -> RecordedScan {
        if self.ranges_mm.is_empty() && !self.ranges.is_empty() {
            self.ranges_mm = self.ranges.iter().map(|&m| (m * 1000.0).round().clamp(0.0, f64::from(u16::MAX)) as u16).collect();
            for &[beam, code] in &self.range_codes {
                if let Some(slot) = self.ranges_mm.get_mut(usize::from(beam)) {
                    *slot = code;
                }
            }
        }
        self
    }

    /// When the live loop picked the scan up (after draining commands and status).
    pub fn picked_stamp(&self) -> u64 {
        self.decoded_stamp.saturating_add(self.decode_ns)
    }
}

/// One `robot/pose_fix` message (the fields replay compares and the latency tests use).
#[derive(Debug, Clone, Copy, Deserialize)]
pub struct RecordedFix {
    /// The scan's stamp, ns.
    pub scan_stamp: u64,
    /// The fix published, ns.
    pub publish_stamp: u64,
    /// The fix.
    pub pose_in_map: Pose2,
    /// A global (re)localisation fix (recordings before issue 13 have no such field).
    #[serde(default)]
    pub reset: bool,
}

/// One `robot/command` message.
#[derive(Debug, Clone, Copy, Deserialize)]
pub struct RecordedCommand {
    /// When the operator sent it, ns.
    pub stamp: u64,
    /// The pose it carries.
    pub pose_in_map: Pose2,
    /// [`CommandKind`] as `u32`.
    pub kind: u32,
}

#[derive(Debug, Clone, Copy, Deserialize)]
pub(super) struct RecordedStatus {
    pub(super) stamp: u64,
    pub(super) path_index: u32,
}

/// What replay needs from a recording, each list in stamp order.
#[derive(Debug, Clone, Default)]
pub struct Recording {
    /// `robot/scan`, by scan stamp.
    pub scans: Vec<RecordedScan>,
    /// `robot/pose_fix` from scan matching, by scan stamp.
    pub fixes: Vec<RecordedFix>,
    /// `robot/pose_fix` with `reset` (global search), by publish stamp.
    pub global_fixes: Vec<RecordedFix>,
    /// `robot/command`, by stamp.
    pub commands: Vec<RecordedCommand>,
    pub(super) status: Vec<RecordedStatus>,
    /// The attachments (name, bytes): the recorder attaches the configs as `configs/<file>`.
    pub attachments: Vec<(String, Vec<u8>)>,
    /// The file read.
    pub path: PathBuf,
    /// Set when the file ends without its summary (read up to its last complete chunk).
    pub warning: Option<String>,
}

/// Reads the topics replay uses from the recording at `path`. A recording without `robot/scan`
/// is an error; one without `robot/pose_fix` is compared against the scans' own `localized`.
pub fn load(path: &Path) -> Result<Recording, ReplayError> {
    let file = recording::McapFile::open(path)?;
    let mut rec = Recording { path: path.to_path_buf(), ..Recording::default() };
    let read = file.for_each_message(|m| {
        match m.topic {
            "robot/scan" => rec.scans.push(m.decode::<RecordedScan>()?.raw_ranges()),
            "robot/pose_fix" => rec.fixes.push(m.decode()?),
            "robot/command" => rec.commands.push(m.decode()?),
            "robot/status" => rec.status.push(m.decode()?),
            _ => {}
        }
        Ok(())
    })?;
    rec.warning = read.warning;
    if rec.scans.is_empty() {
        return Err(ReplayError::MissingTopic { path: path.to_path_buf(), topic: "robot/scan", why: "replay re-runs the recorded scans" });
    }
    rec.attachments = file.attachments()?;
    rec.scans.sort_by_key(|s| s.scan_stamp);
    (rec.global_fixes, rec.fixes) = std::mem::take(&mut rec.fixes).into_iter().partition(|f| f.reset);
    rec.fixes.sort_by_key(|f| f.scan_stamp);
    rec.global_fixes.sort_by_key(|f| f.publish_stamp);
    rec.commands.sort_by_key(|c| c.stamp);
    rec.status.sort_by_key(|s| s.stamp);
    Ok(rec)
}

impl Recording {
    /// The attachment called `name`, if the recording has one.
    pub fn attachment(&self, name: &str) -> Option<&[u8]> {
        self.attachments.iter().find(|(n, _)| n == name).map(|(_, data)| data.as_slice())
    }

    /// The config the run used, as attached under `name` (`configs/perception.toml`), read as if
    /// it lay at `as_if_at`, so that its relative paths (the map) resolve from there. `None` when
    /// the recording has no such attachment. When the recording carries its map (`map/*.yaml`),
    /// `map.yaml` need not resolve: that attached map is the one the run used.
    pub fn attached_config<T>(&self, name: &str, as_if_at: &Path) -> Result<Option<T>, ReplayError>
    where
        T: serde::de::DeserializeOwned + shared_types::config::Validate,
    {
        let Some(data) = self.attachment(name) else { return Ok(None) };
        let bad = |reason: String| ReplayError::AttachedConfig { path: self.path.clone(), name: name.to_string(), reason };
        let text = std::str::from_utf8(data).map_err(|e| bad(e.to_string()))?;
        let ignored: &[&str] = if self.has_attached_map() { &["map.yaml"] } else { &[] };
        shared_types::config::parse_ignoring(as_if_at, text, ignored).map(Some).map_err(|e| bad(e.to_string()))
    }

    /// The map the run's perception used, as the recorder attached it (`map/<name>.yaml` and
    /// its image): right even when it was not the config's (`robot run --perception-map`) and
    /// wherever the replay runs. `None` for a recording without one (older or trimmed files).
    pub fn attached_map(&self) -> Result<Option<OccupancyGrid>, ReplayError> {
        let bad = |reason: String| ReplayError::AttachedMap { path: self.path.clone(), reason };
        let files: Vec<_> = self.attachments.iter().filter_map(|(name, data)| Some((name.strip_prefix("map/")?, data))).collect();
        let Some((yaml, _)) = files.iter().find(|(name, _)| name.ends_with(".yaml") || name.ends_with(".yml")) else {
            return Ok(None);
        };
        // The map loader reads files (the YAML names its image relative to itself): the
        // attached files go to a private directory, removed when this returns.
        let dir = tempfile::tempdir().map_err(|e| bad(format!("cannot make a directory for it: {e}")))?;
        for (name, data) in &files {
            let Some(file) = Path::new(name).file_name() else { return Err(bad(format!("attachment `map/{name}` has no file name"))) };
            std::fs::write(dir.path().join(file), data).map_err(|e| bad(format!("cannot write {}: {e}", dir.path().join(file).display())))?;
        }
        let (_, grid) = shared_types::map::load_map(&dir.path().join(yaml)).map_err(|e| bad(format!("map/{yaml}: {e}")))?;
        Ok(Some(grid))
    }

    /// Whether the recorder attached the map perception ran on (`map/<name>.yaml`).
    pub fn has_attached_map(&self) -> bool {
        self.attachments.iter().any(|(name, _)| name.starts_with("map/") && (name.ends_with(".yaml") || name.ends_with(".yml")))
    }
}
