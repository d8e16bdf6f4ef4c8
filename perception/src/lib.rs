//! perception: the soft real-time side (thesis §4–§7). Algorithms are plain functions over plain
//! data (`localize`, `plan`); I/O lives at the edges (`lidar`).

pub mod affinity;
pub mod correlative;
pub mod global;
pub mod lidar;
pub mod localize;
pub mod mapping;
pub mod odom_history;
pub mod pipeline;
pub mod plan;
pub mod relocalise;
pub mod replay;
pub mod slam;
pub mod track_deskew;
