//! A protobuf decoder driven by the `FileDescriptorSet` a recording's schema carries (scalar
//! fields only, what our plot topics use): decodes a message without any code generated from
//! our side, so a recording whose descriptor and bytes disagree fails here as in Foxglove.
#![allow(dead_code)]

use prost::Message;
use prost_types::field_descriptor_proto::Type;
use prost_types::FileDescriptorSet;
use serde_json::{json, Map, Value};

/// `data` (one message of schema `name`) as JSON, by the descriptor set `descriptor`.
pub fn decode(descriptor: &[u8], name: &str, data: &[u8]) -> Value {
    let set = FileDescriptorSet::decode(descriptor).unwrap();
    let (package, message) = name.rsplit_once('.').unwrap_or(("", name));
    let file = set.file.iter().find(|f| f.package() == package).unwrap_or_else(|| panic!("no package {package} in the descriptor"));
    let desc = file.message_type.iter().find(|m| m.name() == message).unwrap_or_else(|| panic!("no message {message}"));
    let mut out = Map::new();
    for field in &desc.field {
        // proto3 defaults for absent fields, as a decoder shows them.
        let zero = match field.r#type() {
            Type::Float | Type::Double => json!(0.0),
            Type::Bool => json!(false),
            _ => json!(0),
        };
        out.insert(field.name().to_string(), zero);
    }
    let mut rest = data;
    while !rest.is_empty() {
        let key = varint(&mut rest);
        let (number, wire) = ((key >> 3) as i32, key & 7);
        let field = desc.field.iter().find(|f| f.number() == number).unwrap_or_else(|| panic!("field {number} not in {name}"));
        let value = match (field.r#type(), wire) {
            (Type::Uint64 | Type::Uint32, 0) => json!(varint(&mut rest)),
            (Type::Sint64 | Type::Sint32, 0) => {
                let z = varint(&mut rest);
                json!((z >> 1) as i64 ^ -((z & 1) as i64))
            }
            (Type::Bool, 0) => json!(varint(&mut rest) != 0),
            (Type::Double, 1) => {
                let (b, r) = rest.split_at(8);
                rest = r;
                json!(f64::from_le_bytes(b.try_into().unwrap()))
            }
            (Type::Float, 5) => {
                let (b, r) = rest.split_at(4);
                rest = r;
                json!(f64::from(f32::from_le_bytes(b.try_into().unwrap())))
            }
            (t, w) => panic!("{name}.{}: type {t:?} with wire type {w}", field.name()),
        };
        out.insert(field.name().to_string(), value);
    }
    Value::Object(out)
}

fn varint(rest: &mut &[u8]) -> u64 {
    let mut value = 0u64;
    for shift in (0..64).step_by(7) {
        let (b, r) = rest.split_first().unwrap();
        *rest = r;
        value |= u64::from(b & 0x7f) << shift;
        if b & 0x80 == 0 {
            return value;
        }
    }
    panic!("varint longer than 10 bytes")
}
