//! The recording's binary batch encoding, `robot-columns`: many samples of a high-rate channel
//! (1 kHz odometry, duties, encoder counts, rt-loop's cycle records) in one MCAP message, column
//! by column, so that the file's zstd chunks see slowly changing numbers next to each other.
//!
//! The schema record (encoding `robot-columns`) is JSON: `{"encoding": "...", "columns":
//! [{"name", "type", "delta_from"?}, …]}` with `type` one of `u64`, `i64`, `f64`, `f32`, `bool`.
//! A message is: the row count as an unsigned LEB128 varint, then each column in schema order,
//! each as `rows` zigzag-LEB128 varints of `word − base` (wrapping 64-bit), where `word` is the
//! integer itself, the IEEE-754 bit pattern of a float (`f32`: its 32 bits, zero-extended) or
//! 0/1, and `base` is the same column's word in the previous row (0 for the first), or with
//! `delta_from` the named earlier column's word in the same row (so `wake` is stored as its small
//! distance from `deadline`), or with `step_of` the named earlier column's change since the
//! previous row (0 for the first; so a cycle's `step_ns` is stored as its distance from the gap
//! between two wakes, usually 0). Lossless for every type; `f32` columns hold values the writer
//! rounded to single precision (documented per column where it does).

use serde::{Deserialize, Serialize};
use serde_json::{Map, Number, Value};

/// The MCAP message encoding (and schema encoding) of a column batch.
pub const ENCODING: &str = "robot-columns";

/// The encoding's rule in one sentence, carried in every schema so a file explains itself.
pub const RULE: &str = "rows: LEB128 varint; then per column in order, rows zigzag-LEB128 varints of (word - base) \
wrapping i64; word = integer, IEEE-754 bits (f32: 32 bits zero-extended) or 0/1; base = previous row's word of the \
column (0 first), or with delta_from the named column's word in the same row, or with step_of the named column's word minus its word in the previous row (0 first)";

/// A column's value type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Kind {
    /// Unsigned 64-bit integer (stamps, counters).
    U64,
    /// Signed 64-bit integer.
    I64,
    /// Double precision float.
    F64,
    /// Single precision float.
    F32,
    /// Boolean.
    Bool,
}

/// One column.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Column {
    /// Field name in each decoded row.
    pub name: String,
    /// Value type.
    #[serde(rename = "type")]
    pub kind: Kind,
    /// Store as the difference to this earlier column of the same row instead of the previous row.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub delta_from: Option<String>,
    /// Store as the difference to this earlier column's change since the previous row.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub step_of: Option<String>,
    /// What the column means (units).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub description: String,
}

impl Column {
    /// A column coded against the previous row.
    pub fn new(name: &str, kind: Kind, description: &str) -> Column {
        Column { name: name.into(), kind, delta_from: None, step_of: None, description: description.into() }
    }

    /// A column coded against `base`, an earlier column of the same row.
    pub fn from(name: &str, kind: Kind, base: &str, description: &str) -> Column {
        Column { name: name.into(), kind, delta_from: Some(base.into()), step_of: None, description: description.into() }
    }

    /// A column coded against the change of `base`, an earlier column, since the previous row.
    pub fn step_of(name: &str, kind: Kind, base: &str, description: &str) -> Column {
        Column { name: name.into(), kind, delta_from: None, step_of: Some(base.into()), description: description.into() }
    }
}

/// The schema of a column batch.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Schema {
    /// [`RULE`].
    pub encoding: String,
    /// The columns, in the order a message stores them.
    pub columns: Vec<Column>,
}

/// A value of one cell, typed as its column.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Cell {
    /// `u64` column.
    U64(u64),
    /// `i64` column.
    I64(i64),
    /// `f64` column.
    F64(f64),
    /// `f32` column.
    F32(f32),
    /// `bool` column.
    Bool(bool),
}

impl Cell {
    fn word(self) -> i64 {
        match self {
            Cell::U64(v) => v as i64,
            Cell::I64(v) => v,
            Cell::F64(v) => v.to_bits() as i64,
            Cell::F32(v) => i64::from(v.to_bits()),
            Cell::Bool(v) => i64::from(v),
        }
    }
}

/// Why a schema or a message cannot be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct ColumnsError(pub String);

impl Schema {
    /// A schema of `columns`; an error when a `delta_from` names no earlier column.
    pub fn new(columns: Vec<Column>) -> Result<Schema, ColumnsError> {
        let schema = Schema { encoding: RULE.into(), columns };
        schema.bases()?;
        Ok(schema)
    }

    /// Parses a schema record's data.
    pub fn parse(data: &[u8]) -> Result<Schema, ColumnsError> {
        let schema: Schema = serde_json::from_slice(data).map_err(|e| ColumnsError(format!("bad robot-columns schema: {e}")))?;
        schema.bases()?;
        Ok(schema)
    }

    /// The schema record's data (JSON).
    pub fn to_json(&self) -> Vec<u8> {
        serde_json::to_vec(self).unwrap_or_default()
    }

    /// For each column, what it is coded against.
    fn bases(&self) -> Result<Vec<Base>, ColumnsError> {
        self.columns
            .iter()
            .enumerate()
            .map(|(i, c)| {
                let find = |key: &str, base: &str| {
                    self.columns[..i].iter().position(|b| b.name == base).ok_or_else(|| ColumnsError(format!("column `{}`: {key} `{base}` is not an earlier column", c.name)))
                };
                match (&c.delta_from, &c.step_of) {
                    (None, None) => Ok(Base::Previous),
                    (Some(base), None) => Ok(Base::Column(find("delta_from", base)?)),
                    (None, Some(base)) => Ok(Base::Step(find("step_of", base)?)),
                    (Some(_), Some(_)) => Err(ColumnsError(format!("column `{}`: give delta_from or step_of, not both", c.name))),
                }
            })
            .collect()
    }

    /// Encodes `rows` (each as many cells as columns, in order); a row of another length or a
    /// cell of another type is an error naming the column.
    pub fn encode(&self, rows: &[Vec<Cell>]) -> Result<Vec<u8>, ColumnsError> {
        let bases = self.bases()?;
        let mut out = Vec::with_capacity(rows.len() * self.columns.len() * 2 + 4);
        put_varint(&mut out, rows.len() as u64);
        for (col, column) in self.columns.iter().enumerate() {
            let mut previous = 0i64;
            for (r, row) in rows.iter().enumerate() {
                let cell = *row.get(col).ok_or_else(|| ColumnsError(format!("row {r} has {} cells, not {}", row.len(), self.columns.len())))?;
                if !cell_fits(cell, column.kind) {
                    return Err(ColumnsError(format!("row {r}, column `{}`: {cell:?} is not {:?}", column.name, column.kind)));
                }
                let word = cell.word();
                let base = match bases[col] {
                    Base::Column(b) => row[b].word(),
                    Base::Step(b) if r > 0 => row[b].word().wrapping_sub(rows[r - 1][b].word()),
                    Base::Step(_) => 0,
                    Base::Previous => previous,
                };
                put_varint(&mut out, zigzag(word.wrapping_sub(base)));
                previous = word;
            }
        }
        Ok(out)
    }

    /// Decodes a message into one JSON object per row (floats exact; `f32` widened to `f64`).
    pub fn decode(&self, data: &[u8]) -> Result<Vec<Map<String, Value>>, ColumnsError> {
        let bases = self.bases()?;
        let mut at = 0usize;
        let rows = usize::try_from(get_varint(data, &mut at)?).map_err(|_| ColumnsError("row count too large".into()))?;
        // Every cell takes at least one byte: a count beyond that is damage, not a reason to allocate.
        if rows.saturating_mul(self.columns.len()) > data.len() {
            return Err(ColumnsError(format!("{rows} rows of {} columns cannot fit in {} bytes", self.columns.len(), data.len())));
        }
        let mut words = vec![0i64; rows * self.columns.len()];
        let width = self.columns.len();
        for (col, column) in self.columns.iter().enumerate() {
            let mut previous = 0i64;
            for r in 0..rows {
                let delta = unzigzag(get_varint(data, &mut at).map_err(|e| ColumnsError(format!("column `{}`, row {r}: {}", column.name, e.0)))?);
                let base = match bases[col] {
                    Base::Column(b) => words[r * width + b],
                    Base::Step(b) if r > 0 => words[r * width + b].wrapping_sub(words[(r - 1) * width + b]),
                    Base::Step(_) => 0,
                    Base::Previous => previous,
                };
                let word = base.wrapping_add(delta);
                words[r * width + col] = word;
                previous = word;
            }
        }
        if at != data.len() {
            return Err(ColumnsError(format!("{} bytes left after {rows} rows", data.len() - at)));
        }
        let mut out = Vec::with_capacity(rows);
        for r in 0..rows {
            let mut row = Map::new();
            for (col, column) in self.columns.iter().enumerate() {
                let word = words[r * width + col];
                let value = match column.kind {
                    Kind::U64 => Value::from(word as u64),
                    Kind::I64 => Value::from(word),
                    Kind::F64 => float(f64::from_bits(word as u64)),
                    Kind::F32 => float(f64::from(f32::from_bits(word as u32))),
                    Kind::Bool => Value::Bool(word != 0),
                };
                row.insert(column.name.clone(), value);
            }
            out.push(row);
        }
        Ok(out)
    }
}

/// What a column's words are coded against.
#[derive(Debug, Clone, Copy)]
enum Base {
    Previous,
    Column(usize),
    Step(usize),
}

fn float(v: f64) -> Value {
    // JSON has no NaN or infinity: such a cell reads as null, as serde_json writes it.
    Number::from_f64(v).map(Value::Number).unwrap_or(Value::Null)
}

fn cell_fits(cell: Cell, kind: Kind) -> bool {
    matches!((cell, kind), (Cell::U64(_), Kind::U64) | (Cell::I64(_), Kind::I64) | (Cell::F64(_), Kind::F64) | (Cell::F32(_), Kind::F32) | (Cell::Bool(_), Kind::Bool))
}

fn zigzag(v: i64) -> u64 {
    ((v << 1) ^ (v >> 63)) as u64
}

fn unzigzag(v: u64) -> i64 {
    ((v >> 1) as i64) ^ -((v & 1) as i64)
}

fn put_varint(out: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        out.push((v as u8) | 0x80);
        v >>= 7;
    }
    out.push(v as u8);
}

fn get_varint(data: &[u8], at: &mut usize) -> Result<u64, ColumnsError> {
    let mut v = 0u64;
    for shift in (0..64).step_by(7) {
        let byte = *data.get(*at).ok_or_else(|| ColumnsError(format!("message ends inside a number at byte {}", *at)))?;
        *at += 1;
        v |= u64::from(byte & 0x7f) << shift;
        if byte & 0x80 == 0 {
            return Ok(v);
        }
    }
    Err(ColumnsError(format!("a number longer than 10 bytes ends at byte {}", *at)))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn schema() -> Schema {
        Schema::new(vec![
            Column::new("deadline", Kind::U64, "ns"),
            Column::from("wake", Kind::U64, "deadline", "ns"),
            Column::new("x", Kind::F64, "m"),
            Column::new("duty", Kind::F32, ""),
            Column::new("pulses", Kind::I64, ""),
            Column::new("ok", Kind::Bool, ""),
            Column::step_of("step", Kind::U64, "wake", "ns"),
        ])
        .unwrap()
    }

    #[test]
    fn rows_round_trip_exactly() {
        let s = schema();
        let rows: Vec<Vec<Cell>> = (0..50u64)
            .map(|i| vec![Cell::U64(1_000_000 * i + 5), Cell::U64(1_000_000 * i + 30_000 + i), Cell::F64(0.1 + 0.2 * i as f64), Cell::F32(0.5 - i as f32 * 1e-3), Cell::I64(-(i as i64) * 7), Cell::Bool(i % 3 == 0), Cell::U64(1_000_001 + i % 2)])
            .chain([vec![Cell::U64(u64::MAX), Cell::U64(0), Cell::F64(f64::MIN_POSITIVE), Cell::F32(f32::MAX), Cell::I64(i64::MIN), Cell::Bool(true), Cell::U64(7)]])
            .collect();
        let bytes = s.encode(&rows).unwrap();
        let back = Schema::parse(&s.to_json()).unwrap().decode(&bytes).unwrap();
        assert_eq!(back.len(), rows.len());
        for (row, got) in rows.iter().zip(&back) {
            let expect = |c: &Cell| match *c {
                Cell::U64(v) => Value::from(v),
                Cell::I64(v) => Value::from(v),
                Cell::F64(v) => Value::from(v),
                Cell::F32(v) => Value::from(f64::from(v)),
                Cell::Bool(v) => Value::from(v),
            };
            let names = ["deadline", "wake", "x", "duty", "pulses", "ok", "step"];
            for (cell, name) in row.iter().zip(names) {
                assert_eq!(got[name], expect(cell), "{name}");
            }
        }
        assert_eq!(back[3]["x"].as_f64().unwrap().to_bits(), (0.1 + 0.2 * 3.0f64).to_bits());
    }

    #[test]
    fn damage_and_bad_schemas_are_errors() {
        let s = schema();
        let bytes = s.encode(&[vec![Cell::U64(1), Cell::U64(2), Cell::F64(1.0), Cell::F32(1.0), Cell::I64(1), Cell::Bool(false), Cell::U64(3)]]).unwrap();
        assert!(s.decode(&bytes[..bytes.len() - 1]).unwrap_err().0.contains("ends inside"));
        assert!(s.decode(&[bytes.as_slice(), &[0]].concat()).unwrap_err().0.contains("left after"));
        assert!(s.decode(&[0xff, 0xff, 0xff, 0x7f]).unwrap_err().0.contains("cannot fit"));
        assert!(s.encode(&[vec![Cell::F64(1.0)]]).unwrap_err().0.contains("deadline"));
        let bad = Schema::new(vec![Column::from("wake", Kind::U64, "deadline", "")]).unwrap_err();
        assert!(bad.0.contains("delta_from `deadline`"), "{bad}");
        assert!(Schema::parse(b"{}").is_err());
    }
}
