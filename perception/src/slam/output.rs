//! The map builder's files: `map.yaml` + `map.pgm` (via shared-types' map_server writer),
//! `trajectory.txt` (`t x y θ` per scan), `map.png` (map, trajectory, loop closures) and
//! `report.json`. Everything is written into a hidden temporary folder inside DIR, then renamed
//! into place, `map.yaml` last: a reader sees complete files or none.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use shared_types::map::{save_map, OccupancyGrid, FREE, OCCUPIED};
use shared_types::Pose2;

use super::LoopClosure;

/// A file that cannot be written.
#[derive(Debug, thiserror::Error)]
#[error("{}: {reason}", path.display())]
pub struct OutputError {
    /// The file or folder.
    pub path: PathBuf,
    /// Why.
    pub reason: String,
}

fn io_err(path: &Path) -> impl Fn(std::io::Error) -> OutputError + '_ {
    move |e| OutputError { path: path.to_path_buf(), reason: e.to_string() }
}

/// `t x y θ` per scan, 6 decimals (the log's stamp precision).
pub fn trajectory_text(stamps: &[f64], poses: &[Pose2]) -> String {
    let mut text = String::with_capacity(poses.len() * 48);
    for (t, p) in stamps.iter().zip(poses) {
        text.push_str(&format!("{t:.6} {:.6} {:.6} {:.6}\n", p.x, p.y, p.theta));
    }
    text
}

/// RGB picture: free white, occupied black, unknown grey, trajectory blue, closures red.
pub fn render_png(grid: &OccupancyGrid, poses: &[Pose2], closures: &[LoopClosure]) -> Result<Vec<u8>, String> {
    let (w, h) = (grid.width, grid.height);
    let mut rgb = vec![0u8; w * h * 3];
    for iy in 0..h {
        for ix in 0..w {
            let v = match grid.cells[iy * w + ix] {
                FREE => 255,
                OCCUPIED => 0,
                _ => 180,
            };
            let i = ((h - 1 - iy) * w + ix) * 3;
            rgb[i..i + 3].copy_from_slice(&[v, v, v]);
        }
    }
    let mut plot = |x: f64, y: f64, color: [u8; 3]| {
        let (ix, iy) = grid.cell_of(x, y);
        if ix >= 0 && iy >= 0 && (ix as usize) < w && (iy as usize) < h {
            let i = ((h - 1 - iy as usize) * w + ix as usize) * 3;
            rgb[i..i + 3].copy_from_slice(&color);
        }
    };
    for c in closures {
        let (Some(a), Some(b)) = (poses.get(c.scan), poses.get(c.submap_first_scan)) else { continue };
        let steps = (a.distance_to(b) / grid.resolution).ceil().max(1.0) as usize;
        for s in 0..=steps {
            let f = s as f64 / steps as f64;
            plot(a.x + f * (b.x - a.x), a.y + f * (b.y - a.y), [220, 30, 30]);
        }
    }
    for p in poses {
        plot(p.x, p.y, [30, 60, 230]);
    }
    rgb_png(w, h, &rgb)
}

/// `rgb` (8-bit RGB rows, top row first) of a `w` × `h` picture as PNG bytes.
pub(crate) fn rgb_png(w: usize, h: usize, rgb: &[u8]) -> Result<Vec<u8>, String> {
    let mut out = Vec::new();
    {
        let mut encoder = png::Encoder::new(&mut out, w as u32, h as u32);
        encoder.set_color(png::ColorType::Rgb);
        encoder.set_depth(png::BitDepth::Eight);
        let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
        writer.write_image_data(rgb).map_err(|e| e.to_string())?;
    }
    Ok(out)
}

/// Everything the builder writes.
#[derive(Debug)]
pub struct Outputs<'a> {
    /// The grid.
    pub grid: &'a OccupancyGrid,
    /// Stamp per scan.
    pub stamps: &'a [f64],
    /// Pose per scan.
    pub poses: &'a [Pose2],
    /// Loop closures.
    pub closures: &'a [LoopClosure],
    /// `report.json`'s content.
    pub report: &'a serde_json::Value,
}

/// Writes the outputs into `dir` (created if missing).
pub fn write_outputs(dir: &Path, out: &Outputs<'_>) -> Result<(), OutputError> {
    std::fs::create_dir_all(dir).map_err(io_err(dir))?;
    let tmp = dir.join(format!(".map-build-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).map_err(io_err(&tmp))?;
    let result = write_into(&tmp, out).and_then(|()| {
        for name in ["map.pgm", "trajectory.txt", "map.png", "report.json", "map.yaml"] {
            let (from, to) = (tmp.join(name), dir.join(name));
            std::fs::rename(&from, &to).map_err(io_err(&to))?;
        }
        Ok(())
    });
    let _ = std::fs::remove_dir_all(&tmp);
    result
}

fn write_into(tmp: &Path, out: &Outputs<'_>) -> Result<(), OutputError> {
    let yaml = tmp.join("map.yaml");
    save_map(&yaml, out.grid).map_err(|e| OutputError { path: yaml.clone(), reason: e.reason })?;
    let write = |name: &str, bytes: &[u8]| -> Result<(), OutputError> {
        let path = tmp.join(name);
        let mut f = std::fs::File::create(&path).map_err(io_err(&path))?;
        f.write_all(bytes).and_then(|()| f.sync_all()).map_err(io_err(&path))
    };
    write("trajectory.txt", trajectory_text(out.stamps, out.poses).as_bytes())?;
    let png = render_png(out.grid, out.poses, out.closures).map_err(|reason| OutputError { path: tmp.join("map.png"), reason })?;
    write("map.png", &png)?;
    let json = serde_json::to_string_pretty(out.report).map_err(|e| OutputError { path: tmp.join("report.json"), reason: e.to_string() })?;
    write("report.json", json.as_bytes())
}
