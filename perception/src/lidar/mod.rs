//! lidar (in progress).
