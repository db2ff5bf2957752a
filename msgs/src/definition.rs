//! Message definitions: `.msg` text plus the types it refers to.

/// The static description of one message type.
#[derive(Debug)]
pub struct MsgDef {
    pub package: &'static str,
    pub name: &'static str,
    /// The `.msg` file as shipped in `msgs/defs/<package>/msg/<name>.msg`.
    pub text: &'static str,
    /// The message types its fields use directly, in field order.
    pub dependencies: &'static [&'static MsgDef],
}

/// The separator rosbag2 writes between definitions in a `ros2msg` schema.
pub const SCHEMA_SEPARATOR: &str = "================================================================================";

impl MsgDef {
    /// `pkg/msg/Type`, as `ros2 topic list -t` prints it.
    pub fn ros_name(&self) -> String {
        format!("{}/msg/{}", self.package, self.name)
    }

    /// `pkg::msg::dds_::Type_`, the type name on the wire.
    pub fn dds_type_name(&self) -> String {
        format!("{}::msg::dds_::{}_", self.package, self.name)
    }

    /// Every type this one needs, transitively, each once, depth first in
    /// field order.
    pub fn all_dependencies(&self) -> Vec<&'static MsgDef> {
        fn walk(def: &MsgDef, out: &mut Vec<&'static MsgDef>) {
            for dep in def.dependencies {
                if !out.iter().any(|seen| std::ptr::eq(*seen, *dep)) {
                    out.push(dep);
                    walk(dep, out);
                }
            }
        }
        let mut out = Vec::new();
        walk(self, &mut out);
        out
    }

    /// `pkg/Type`: how a `.msg` file's fields name the type.
    pub fn field_type_name(&self) -> String {
        format!("{}/{}", self.package, self.name)
    }

    /// The complete `ros2msg` schema, as rosbag2's MCAP plugin stores it.
    /// Each dependency is headed `MSG: pkg/Type`, the name the fields use:
    /// Foxglove's parser (`@foxglove/rosmsg`) matches a qualified field type
    /// to the header exactly, so `MSG: pkg/msg/Type` would leave every
    /// nested type unresolved there. rosbags writes the same form.
    pub fn ros2msg_schema(&self) -> String {
        let mut schema = self.text.trim_end().to_string();
        for dep in self.all_dependencies() {
            schema.push('\n');
            schema.push_str(SCHEMA_SEPARATOR);
            schema.push_str("\nMSG: ");
            schema.push_str(&dep.field_type_name());
            schema.push('\n');
            schema.push_str(dep.text.trim_end());
        }
        schema.push('\n');
        schema
    }
}
