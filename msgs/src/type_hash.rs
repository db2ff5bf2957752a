//! RIHS01 type hashes (REP 2011), as Jazzy and later announce them for every
//! endpoint (`ros2 topic info -v` prints them): SHA-256 of the type
//! description (the type's fields and every type it refers to, default
//! values left out) written as JSON the way `rosidl_generator_type_description`
//! writes it. Computed from our `.msg` texts; `tests/type_hashes.rs` checks
//! them against the hashes the ROS 2 wheels ship.
//!
//! Written by hand: the description is a few nested lists of identifiers,
//! and its hash depends on the exact separators (`", "`, `": "`) and key order
//! of Python's `json.dumps`, which no JSON crate's formatter reproduces.

use crate::definition::MsgDef;
use crate::services::{Half, SrvDef};
use sha2::{Digest, Sha256};
use std::fmt::Write;

/// `RIHS01_<64 hex digits>` for `def`.
pub fn type_hash(def: &MsgDef) -> String {
    rihs01(&type_description_json(def))
}

/// `RIHS01_<64 hex digits>` for one half of a service: what ROS 2 (Kilted's
/// rmw_fastrtps) announces on the service's request reader and reply writer,
/// the request's hash on the one and the response's on the other.
pub fn service_half_hash(srv: &SrvDef, half: Half) -> String {
    rihs01(&service_half_description_json(srv, half))
}

fn rihs01(description: &str) -> String {
    let digest = Sha256::digest(description.as_bytes());
    let mut out = String::from("RIHS01_");
    for byte in digest {
        let _ = write!(out, "{byte:02x}");
    }
    out
}

/// The hashed text: `{"type_description": …, "referenced_type_descriptions": [...]}`,
/// the referenced types sorted by name.
pub fn type_description_json(def: &MsgDef) -> String {
    description_json(&def.ros_name(), def.package, def.text, def.all_dependencies())
}

/// The hashed text for one half of a service, as for a message.
pub fn service_half_description_json(srv: &SrvDef, half: Half) -> String {
    let mut referenced: Vec<&'static MsgDef> = Vec::new();
    for dep in srv.dependencies(half) {
        for def in std::iter::once(*dep).chain(dep.all_dependencies()) {
            if !referenced.iter().any(|seen| std::ptr::eq(*seen, def)) {
                referenced.push(def);
            }
        }
    }
    description_json(&srv.ros_name(half), srv.package, srv.text(half), referenced)
}

fn description_json(type_name: &str, package: &str, text: &str, mut referenced: Vec<&MsgDef>) -> String {
    referenced.sort_by_key(|d| d.ros_name());
    let referenced: Vec<String> = referenced.iter().map(|d| individual(&d.ros_name(), d.package, d.text)).collect();
    format!("{{\"type_description\": {}, \"referenced_type_descriptions\": [{}]}}", individual(type_name, package, text), referenced.join(", "))
}

fn individual(type_name: &str, package: &str, text: &str) -> String {
    let mut fields: Vec<String> = fields(package, text).into_iter().map(|f| f.json()).collect();
    if fields.is_empty() {
        // rosidl gives an empty message one placeholder field.
        fields.push(Field { name: "structure_needs_at_least_one_member".into(), type_id: UINT8, capacity: 0, string_capacity: 0, nested: String::new() }.json());
    }
    format!("{{\"type_name\": \"{type_name}\", \"fields\": [{}]}}", fields.join(", "))
}

/// `type_description_interfaces/msg/FieldType` ids.
const NESTED: u8 = 1;
const UINT8: u8 = 3;
const STRING: u8 = 17;
const WSTRING: u8 = 18;
const BOUNDED_STRING: u8 = 21;
const BOUNDED_WSTRING: u8 = 22;
/// Added to an element's id for a fixed array, a bounded and an unbounded sequence.
const ARRAY: u8 = 48;
const BOUNDED_SEQUENCE: u8 = 96;
const UNBOUNDED_SEQUENCE: u8 = 144;

struct Field {
    name: String,
    type_id: u8,
    capacity: u64,
    string_capacity: u64,
    nested: String,
}

impl Field {
    fn json(&self) -> String {
        format!(
            "{{\"name\": \"{}\", \"type\": {{\"type_id\": {}, \"capacity\": {}, \"string_capacity\": {}, \"nested_type_name\": \"{}\"}}}}",
            self.name, self.type_id, self.capacity, self.string_capacity, self.nested
        )
    }
}

/// The fields of a `.msg` text (constants and comments left out).
fn fields(package: &str, text: &str) -> Vec<Field> {
    let mut out = Vec::new();
    for line in text.lines() {
        let line = line.split('#').next().unwrap_or("").trim();
        let mut parts = line.split_whitespace();
        let (Some(type_token), Some(name)) = (parts.next(), parts.next()) else { continue };
        if name.contains('=') || parts.clone().next().is_some_and(|p| p.starts_with('=')) {
            continue; // a constant
        }
        let (element, array) = match type_token.find('[') {
            Some(i) => (&type_token[..i], Some(&type_token[i + 1..type_token.len() - 1])),
            None => (type_token, None),
        };
        let (mut type_id, string_capacity, nested) = if let Some(bound) = element.strip_prefix("string<=") {
            (BOUNDED_STRING, bound.parse().unwrap_or(0), String::new())
        } else if let Some(bound) = element.strip_prefix("wstring<=") {
            (BOUNDED_WSTRING, bound.parse().unwrap_or(0), String::new())
        } else if let Some(id) = primitive(element) {
            (id, 0, String::new())
        } else {
            (NESTED, 0, nested_name(package, element))
        };
        let capacity = match array {
            None => 0,
            Some("") => {
                type_id += UNBOUNDED_SEQUENCE;
                0
            }
            Some(bound) if bound.starts_with("<=") => {
                type_id += BOUNDED_SEQUENCE;
                bound[2..].parse().unwrap_or(0)
            }
            Some(size) => {
                type_id += ARRAY;
                size.parse().unwrap_or(0)
            }
        };
        out.push(Field { name: name.to_string(), type_id, capacity, string_capacity, nested });
    }
    out
}

fn primitive(name: &str) -> Option<u8> {
    Some(match name {
        "int8" => 2,
        // `char` is uint8 in ROS 2's .msg → IDL mapping; `byte` is octet.
        "uint8" | "char" => UINT8,
        "int16" => 4,
        "uint16" => 5,
        "int32" => 6,
        "uint32" => 7,
        "int64" => 8,
        "uint64" => 9,
        "float32" => 10,
        "float64" => 11,
        "bool" => 15,
        "byte" => 16,
        "string" => STRING,
        "wstring" => WSTRING,
        _ => return None,
    })
}

/// `pkg/msg/Type` for a field's type as the `.msg` writes it (`Pose` in its
/// own package, `std_msgs/Header`, or the old `time` / `duration`).
fn nested_name(package: &str, element: &str) -> String {
    match element {
        "time" => "builtin_interfaces/msg/Time".into(),
        "duration" => "builtin_interfaces/msg/Duration".into(),
        // A bare `Header` is std_msgs' in any package (rosidl's rule).
        "Header" => "std_msgs/msg/Header".into(),
        _ => match element.split_once('/') {
            Some((package, name)) => format!("{package}/msg/{}", name.rsplit('/').next().unwrap_or(name)),
            None => format!("{package}/msg/{element}"),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::RosMessage;

    #[test]
    fn joint_state_hashes_as_the_kilted_wheels_ship_it() {
        // sensor_msgs/msg/JointState.json of the ros-kilted-sensor-msgs wheel.
        let def = <crate::sensor_msgs::JointState as RosMessage>::definition();
        assert_eq!(type_hash(def), "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e");
        let json = type_description_json(def);
        assert!(json.starts_with("{\"type_description\": {\"type_name\": \"sensor_msgs/msg/JointState\", \"fields\": [{\"name\": \"header\", \"type\": {\"type_id\": 1,"), "{json}");
        assert!(json.contains("{\"name\": \"position\", \"type\": {\"type_id\": 155, \"capacity\": 0"), "float64[] is an unbounded sequence of double: {json}");
    }

    #[test]
    fn parameter_service_halves_hash_as_rclpy_announces_them() {
        // What rclpy 9.1.2 on Fast DDS announced for its own node's
        // get_parameters request reader and reply writer.
        let srv = &crate::services::GET_PARAMETERS;
        assert_eq!(service_half_hash(srv, Half::Request), "RIHS01_135a9e1c3d7cebef792f6687d7ddf99949b21a0bd9a320d863a9110a3f5cf4d6");
        assert_eq!(service_half_hash(srv, Half::Response), "RIHS01_9fa773b46e39cc5d02db6224d8fd520bb9caeeffc2b27c96c1e59431baba9f2a");
        let json = service_half_description_json(srv, Half::Response);
        assert!(json.contains("\"referenced_type_descriptions\": [{\"type_name\": \"rcl_interfaces/msg/ParameterValue\""), "{json}");
    }

    #[test]
    fn arrays_bounds_and_constants_are_read_as_rosidl_reads_them() {
        static DEF: MsgDef = MsgDef { package: "p", name: "T", text: "uint8 KIND=3\nfloat64[36] covariance\nstring<=8[<=4] tags # comment\nchar c\nHeader h\nPose p\n", dependencies: &[] };
        let f = fields(DEF.package, DEF.text);
        assert_eq!(f.len(), 5, "the constant is no field");
        assert_eq!((f[0].type_id, f[0].capacity), (11 + ARRAY, 36));
        assert_eq!((f[1].type_id, f[1].capacity, f[1].string_capacity), (BOUNDED_STRING + BOUNDED_SEQUENCE, 4, 8));
        assert_eq!(f[2].type_id, UINT8);
        assert_eq!((f[3].type_id, f[3].nested.as_str()), (NESTED, "std_msgs/msg/Header"));
        assert_eq!(f[4].nested, "p/msg/Pose", "an unqualified type is of the same package");
    }
}
