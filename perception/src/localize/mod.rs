//! localize (in progress).
