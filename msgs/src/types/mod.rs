//! The message types, one module per ROS package.

pub mod acrobotics_msgs;
pub mod builtin_interfaces;
pub mod geometry_msgs;
pub mod grid_map_msgs;
pub mod nav_msgs;
pub mod rosgraph_msgs;
pub mod sensor_msgs;
pub mod std_msgs;
pub mod tf2_msgs;
pub mod trajectory_msgs;

/// Declares a type's [`MsgDef`](crate::MsgDef) static (with the `.msg`
/// text from `msgs/defs`) and its [`RosMessage`](crate::RosMessage) impl.
macro_rules! ros_message {
    ($ty:ident, $def:ident, $pkg:literal, [$($dep:path),* $(,)?]) => {
        pub static $def: $crate::MsgDef = $crate::MsgDef {
            package: $pkg,
            name: stringify!($ty),
            text: include_str!(concat!(
                env!("CARGO_MANIFEST_DIR"), "/defs/", $pkg, "/msg/", stringify!($ty), ".msg"
            )),
            dependencies: &[$(&$dep),*],
        };
        impl $crate::RosMessage for $ty {
            fn definition() -> &'static $crate::MsgDef {
                &$def
            }
        }
    };
}
pub(crate) use ros_message;
