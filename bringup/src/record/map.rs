//! The map as one `foxglove.Grid` message: map_server cell values (0 free, 100 occupied, −1
//! unknown) as one INT8 per cell, rows from the bottom (the grid's and Foxglove's order agree).

use serde_json::{json, Value};
use shared_types::map::OccupancyGrid;
use shared_types::Stamp;

use super::encode::{fox_pose, fox_time};

/// Foxglove's `NumericType.INT8`.
const INT8: u32 = 2;

/// The grid message for `grid` at `stamp`.
pub fn grid_message(grid: &OccupancyGrid, stamp: Stamp) -> Value {
    let bytes: Vec<u8> = grid.cells.iter().map(|&c| c as u8).collect();
    json!({
        "timestamp": fox_time(stamp), "frame_id": "map", "pose": fox_pose(grid.origin),
        "column_count": grid.width, "cell_size": { "x": grid.resolution, "y": grid.resolution },
        "row_stride": grid.width, "cell_stride": 1,
        "fields": [{ "name": "occupancy", "offset": 0, "type": INT8 }],
        "data": base64(&bytes),
    })
}

/// Standard base64 with padding (RFC 4648 §4), as JSON Schema's `contentEncoding: base64` means.
pub fn base64(bytes: &[u8]) -> String {
    const ALPHABET: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut out = String::with_capacity(bytes.len().div_ceil(3) * 4);
    for chunk in bytes.chunks(3) {
        let b = [chunk[0], chunk.get(1).copied().unwrap_or(0), chunk.get(2).copied().unwrap_or(0)];
        let n = (u32::from(b[0]) << 16) | (u32::from(b[1]) << 8) | u32::from(b[2]);
        for (i, shift) in [18, 12, 6, 0].into_iter().enumerate() {
            if i <= chunk.len() {
                out.push(ALPHABET[((n >> shift) & 63) as usize] as char);
            } else {
                out.push('=');
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base64_matches_rfc4648_vectors() {
        for (plain, encoded) in [("", ""), ("f", "Zg=="), ("fo", "Zm8="), ("foo", "Zm9v"), ("foob", "Zm9vYg=="), ("fooba", "Zm9vYmE="), ("foobar", "Zm9vYmFy")] {
            assert_eq!(base64(plain.as_bytes()), encoded);
        }
    }
}
