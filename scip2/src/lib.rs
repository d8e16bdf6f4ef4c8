//! The pure SCIP 2.0 codec (scip2.md): request encoding, reply parsing, checksums, character
//! encodings, status codes, scan assembly. No I/O: bytes in, values out.
