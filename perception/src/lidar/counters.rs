//! What the driver saw and did, for status and recording (issue 3: "counters for all of these").

/// Plain counters; never reset while the process runs.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct LidarCounters {
    /// Scans delivered.
    pub scans: u64,
    /// Scans dropped because a line's checksum did not match.
    pub checksum_errors: u64,
    /// Replies dropped because their structure or length was wrong (lost lines, cut replies).
    pub malformed: u64,
    /// Lines skipped outside any reply while resyncing (garbage, partial lines).
    pub garbage_lines: u64,
    /// Stream restarts (QT + MD) after no data for `stall_periods` scan periods.
    pub stall_restarts: u64,
    /// Error statuses in the stream (MD refused, hardware fault …).
    pub stream_errors: u64,
    /// Successful connects (handshake done, streaming started).
    pub connects: u64,
    /// Connect attempts that failed (any reason, including the ones below).
    pub connect_failures: u64,
    /// Connect attempts that found a device that is not a URG.
    pub not_urg: u64,
    /// Times the device vanished (EIO, BrokenPipe, ENOENT …) and a reconnect began.
    pub device_lost: u64,
    /// Times the sensor fell back from SCIP 1.1 and was switched with `SCIP2.0`.
    pub scip11_switches: u64,
    /// Times the sensor was stuck in time-adjust mode and left it with `TM2`.
    pub tm_mode_exits: u64,
    /// Wraps of the sensor's 24-bit ms clock.
    pub timestamp_wraps: u64,
}
