//! ROS 2 messages as plain serde structs, in `.msg` field order.
//!
//! Each type implements [`RosMessage`]: it knows its ROS name
//! (`pkg/msg/Type`), its DDS type name, its `.msg` text and its complete
//! `ros2msg` schema (the MCAP form: the top-level definition, then every
//! dependency after a line of 80 `=` and `MSG: pkg/Type`, the name its
//! fields use).
//! [`codec`] turns them into CDR bytes with the encapsulation header and back;
//! [`registry`] finds a type by name for the tools that only know a string.

pub mod codec;
pub mod definition;
pub mod registry;
pub mod services;
pub mod type_hash;
pub mod types;

pub use codec::{CodecError, decode, encode};
pub use definition::MsgDef;
pub use types::*;

use serde::{Serialize, de::DeserializeOwned};

/// A message type with its ROS 2 identity and definition.
pub trait RosMessage: Serialize + DeserializeOwned + Clone + std::fmt::Debug + PartialEq + Default + Send + Sync + 'static {
    /// The type's definition: package, name, `.msg` text and dependencies.
    fn definition() -> &'static MsgDef;
}
