//! RIHS01 type description hash (REP-2016).
//!
//! The hashed text is the JSON of `{"type_description": T, "referenced_type_descriptions": [..]}`
//! exactly as rosidl's `json.dumps(..., separators=(', ', ': '))` writes it: fields in `.msg`
//! order, default values removed, referenced types sorted by name, an empty message given the
//! placeholder field `structure_needs_at_least_one_member: uint8`. Constants and comments do not
//! enter the hash.

use std::collections::BTreeMap;
use std::fmt::Write as _;

use sha2::{Digest, Sha256};

use crate::spec::{BaseType, MsgSpec, Multiplicity, Primitive};

/// A type that cannot be hashed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HashError {
    /// A referenced type is not known.
    #[error("type `{0}` (referenced while hashing) is not known")]
    Unknown(String),
}

const STRING: u8 = 17;
const BOUNDED_STRING: u8 = 21;
const NESTED: u8 = 1;

fn json_str(s: &str) -> String {
    // serde_json escapes like Python's json.dumps(ensure_ascii=True) for ASCII names.
    serde_json::to_string(s).unwrap_or_else(|_| format!("\"{s}\""))
}

fn field_json(name: &str, base: &BaseType, mult: Multiplicity) -> String {
    let (single, string_capacity, nested) = match base {
        BaseType::Primitive(p) => (p.type_id(), 0, ""),
        BaseType::String { bound: None } => (STRING, 0, ""),
        BaseType::String { bound: Some(n) } => (BOUNDED_STRING, *n, ""),
        BaseType::Nested(n) => (NESTED, 0, n.as_str()),
    };
    let (offset, capacity) = match mult {
        Multiplicity::Single => (0, 0),
        Multiplicity::Array(n) => (48, n),
        Multiplicity::BoundedSequence(n) => (96, n),
        Multiplicity::Sequence => (144, 0),
    };
    format!(
        "{{\"name\": {}, \"type\": {{\"type_id\": {}, \"capacity\": {capacity}, \
         \"string_capacity\": {string_capacity}, \"nested_type_name\": {}}}}}",
        json_str(name),
        single as u32 + offset,
        json_str(nested)
    )
}

fn description_json(spec: &MsgSpec) -> String {
    let fields: Vec<String> = if spec.fields.is_empty() {
        vec![field_json(
            "structure_needs_at_least_one_member",
            &BaseType::Primitive(Primitive::UInt8),
            Multiplicity::Single,
        )]
    } else {
        spec.fields
            .iter()
            .map(|f| field_json(&f.name, &f.base, f.multiplicity))
            .collect()
    };
    format!(
        "{{\"type_name\": {}, \"fields\": [{}]}}",
        json_str(&spec.type_name()),
        fields.join(", ")
    )
}

/// The canonical JSON text that is hashed for `type_name`.
pub fn hashable_json<'a>(
    type_name: &str,
    spec_of: &dyn Fn(&str) -> Option<&'a MsgSpec>,
) -> Result<String, HashError> {
    let root = spec_of(type_name).ok_or_else(|| HashError::Unknown(type_name.to_string()))?;
    let mut refs: BTreeMap<String, &MsgSpec> = BTreeMap::new();
    let mut stack = vec![root];
    while let Some(s) = stack.pop() {
        for f in &s.fields {
            if let BaseType::Nested(n) = &f.base {
                if !refs.contains_key(n) {
                    let dep = spec_of(n).ok_or_else(|| HashError::Unknown(n.clone()))?;
                    refs.insert(n.clone(), dep);
                    stack.push(dep);
                }
            }
        }
    }
    let root_name = root.type_name();
    let referenced: Vec<String> = refs
        .iter()
        .filter(|(k, _)| **k != root_name)
        .map(|(_, s)| description_json(s))
        .collect();
    Ok(format!(
        "{{\"type_description\": {}, \"referenced_type_descriptions\": [{}]}}",
        description_json(root),
        referenced.join(", ")
    ))
}

/// RIHS01 hash of `type_name`, `RIHS01_<64 lowercase hex>`.
pub fn rihs01<'a>(
    type_name: &str,
    spec_of: &dyn Fn(&str) -> Option<&'a MsgSpec>,
) -> Result<String, HashError> {
    let json = hashable_json(type_name, spec_of)?;
    let digest = Sha256::digest(json.as_bytes());
    let mut out = String::with_capacity(71);
    out.push_str("RIHS01_");
    for b in digest {
        let _ = write!(out, "{b:02x}");
    }
    Ok(out)
}
