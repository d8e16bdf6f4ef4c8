//! Plottable twins of the 1 kHz column channels: one protobuf message per kept sample, with the
//! message's `FileDescriptorSet` as the MCAP schema (schema and message encoding `protobuf`), so
//! Foxglove (and any MCAP + protobuf reader) decodes and plots them from the file alone. Foxglove
//! cannot read our `robot-columns` batches, which keep every sample losslessly for `robot trace`
//! and `perception replay`.
//!
//! Why decimated: measured on the fast thesis run (88 s), the column channels take 2.0 MB of the
//! file; one protobuf message per kept sample costs 27–42 bytes after zstd (the MCAP message
//! header with its jittery log and publish times dominates, not the few payload bytes), so at
//! 1 kHz the twins of odometry, duties and encoder counts alone would add about 9 MB, and at
//! 50 Hz all four twins added 0.56 MB (5.28 MB in all), over the 5 MB. Each twin keeps a sample at
//! most every [`Plot::every_ns`] (by its stamp) and names that rate in its channel metadata
//! (`plot_every_ms`); the full rate stays in the columns. rt-loop's cycle timing is plotted from
//! `robot/timing_summary` (per 100-cycle batch: max and mean wake latency, max compute time),
//! which keeps the worst cycle of every batch where decimation would hide it.

use prost::encoding::{encode_key, encode_varint, WireType};
use prost::Message;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::{DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet};
use recording::columns::{Cell, Kind};

/// The protobuf package of our plot messages (`robot.OdometryPlot`, …).
pub const PACKAGE: &str = "robot";
/// MCAP schema and message encoding of the plot topics.
pub const ENCODING: &str = "protobuf";

/// One plottable topic: which columns of its channel it carries, as which message, how often.
#[derive(Debug, Clone)]
pub struct Plot {
    /// The topic (`robot/odometry_plot`, …).
    pub topic: &'static str,
    /// The message name without package (`OdometryPlot`).
    pub message: &'static str,
    /// A sample is written when its stamp is at least this much after the last one written (ns).
    pub every_ns: u64,
    /// The channel's column names carried, in field order (field numbers from 1).
    pub fields: &'static [&'static str],
}

/// A plot's fields resolved against its channel's column layout.
#[derive(Debug, Clone)]
pub struct Resolved {
    plot: Plot,
    /// Per field: index of its column in a row, and the column's kind.
    columns: Vec<(usize, Kind)>,
}

/// Why a plot cannot be built or a row not encoded (a programming error in a column list; the
/// recorder reports it as an encode error, never panics).
#[derive(Debug, thiserror::Error)]
#[error("plot {topic}: {reason}")]
pub struct PlotError {
    /// The plot topic.
    pub topic: &'static str,
    /// What is wrong.
    pub reason: String,
}

impl Plot {
    /// The full message name (`robot.OdometryPlot`): the MCAP schema name.
    pub fn schema_name(&self) -> String {
        format!("{PACKAGE}.{}", self.message)
    }

    /// Looks each field up in the channel's columns.
    pub fn resolve(&self, columns: &recording::columns::Schema) -> Result<Resolved, PlotError> {
        let found = self
            .fields
            .iter()
            .map(|name| {
                columns.columns.iter().position(|c| c.name == *name).map(|i| (i, columns.columns[i].kind)).ok_or_else(|| PlotError {
                    topic: self.topic,
                    reason: format!("no column {name}"),
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Resolved { plot: self.clone(), columns: found })
    }
}

fn proto_type(kind: Kind) -> Type {
    match kind {
        Kind::U64 => Type::Uint64,
        Kind::I64 => Type::Sint64,
        Kind::F64 => Type::Double,
        Kind::F32 => Type::Float,
        Kind::Bool => Type::Bool,
    }
}

impl Resolved {
    /// The plot's description.
    pub fn plot(&self) -> &Plot {
        &self.plot
    }

    /// The serialized `FileDescriptorSet` of the one message (proto3, one optional scalar field
    /// per column): what Foxglove's protobuf decoder wants as the schema's data.
    pub fn descriptor_set(&self) -> Vec<u8> {
        let field = self
            .plot
            .fields
            .iter()
            .zip(&self.columns)
            .enumerate()
            .map(|(i, (name, (_, kind)))| FieldDescriptorProto {
                name: Some((*name).to_string()),
                number: Some(i as i32 + 1),
                label: Some(Label::Optional as i32),
                r#type: Some(proto_type(*kind) as i32),
                json_name: Some((*name).to_string()),
                ..Default::default()
            })
            .collect();
        let file = FileDescriptorProto {
            name: Some(format!("{PACKAGE}/{}.proto", self.plot.message)),
            package: Some(PACKAGE.into()),
            message_type: vec![DescriptorProto { name: Some(self.plot.message.into()), field, ..Default::default() }],
            syntax: Some("proto3".into()),
            ..Default::default()
        };
        FileDescriptorSet { file: vec![file] }.encode_to_vec()
    }

    /// One row of the channel (in its column order) as the protobuf message, into `out`
    /// (cleared first). proto3 leaves fields at their default (0, false) out of the message.
    pub fn encode(&self, row: &[Cell], out: &mut Vec<u8>) -> Result<(), PlotError> {
        out.clear();
        for (number, (index, kind)) in (1u32..).zip(&self.columns) {
            let cell = row.get(*index).ok_or_else(|| PlotError { topic: self.plot.topic, reason: format!("row has {} cells, field {number} wants #{index}", row.len()) })?;
            match (kind, cell) {
                (Kind::U64, Cell::U64(v)) if *v != 0 => {
                    encode_key(number, WireType::Varint, out);
                    encode_varint(*v, out);
                }
                (Kind::I64, Cell::I64(v)) if *v != 0 => {
                    encode_key(number, WireType::Varint, out);
                    encode_varint(((*v << 1) ^ (*v >> 63)) as u64, out);
                }
                (Kind::F64, Cell::F64(v)) if v.to_bits() != 0 => {
                    encode_key(number, WireType::SixtyFourBit, out);
                    out.extend_from_slice(&v.to_le_bytes());
                }
                (Kind::F32, Cell::F32(v)) if v.to_bits() != 0 => {
                    encode_key(number, WireType::ThirtyTwoBit, out);
                    out.extend_from_slice(&v.to_le_bytes());
                }
                (Kind::Bool, Cell::Bool(true)) => {
                    encode_key(number, WireType::Varint, out);
                    encode_varint(1, out);
                }
                (Kind::U64, Cell::U64(_)) | (Kind::I64, Cell::I64(_)) | (Kind::F64, Cell::F64(_)) | (Kind::F32, Cell::F32(_)) | (Kind::Bool, Cell::Bool(_)) => {}
                (kind, cell) => return Err(PlotError { topic: self.plot.topic, reason: format!("field {number} is {kind:?}, the row has {cell:?}") }),
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use recording::columns::{Column, Schema};

    #[test]
    fn encodes_what_prost_decodes_with_the_descriptor_layout() {
        let columns = Schema::new(vec![
            Column::new("stamp", Kind::U64, ""),
            Column::new("x", Kind::F32, ""),
            Column::new("n", Kind::I64, ""),
            Column::new("d", Kind::F64, ""),
        ])
        .unwrap();
        let plot = Plot { topic: "t/plot", message: "TPlot", every_ns: 1, fields: &["x", "n", "d"] };
        let resolved = plot.resolve(&columns).unwrap();
        let set = FileDescriptorSet::decode(resolved.descriptor_set().as_slice()).unwrap();
        let fields = &set.file[0].message_type[0].field;
        assert_eq!(fields.iter().map(|f| (f.name(), f.number(), f.r#type())).collect::<Vec<_>>(), vec![("x", 1, Type::Float), ("n", 2, Type::Sint64), ("d", 3, Type::Double)]);

        // The same layout as a prost message decodes our bytes.
        #[derive(Clone, PartialEq, prost::Message)]
        struct T {
            #[prost(float, tag = "1")]
            x: f32,
            #[prost(sint64, tag = "2")]
            n: i64,
            #[prost(double, tag = "3")]
            d: f64,
        }
        let mut out = Vec::new();
        resolved.encode(&[Cell::U64(7), Cell::F32(1.5), Cell::I64(-3), Cell::F64(0.0)], &mut out).unwrap();
        assert_eq!(T::decode(out.as_slice()).unwrap(), T { x: 1.5, n: -3, d: 0.0 });
        assert!(resolved.encode(&[Cell::U64(7), Cell::U64(1), Cell::I64(-3), Cell::F64(0.0)], &mut out).is_err());
        assert!(Plot { topic: "t", message: "T", every_ns: 1, fields: &["nope"] }.resolve(&columns).is_err());
    }
}
