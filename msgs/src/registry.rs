//! Find a message type by name at run time, for tools that only have a
//! string (`acro topic echo`, bags): encode, decode and print any
//! registered type.

use crate::{MsgDef, RosMessage, codec, types::*};

/// Something to do with a message type known only at run time; the
/// registry calls `visit::<M>()` with the concrete type.
pub trait MessageVisitor {
    type Output;
    fn visit<M: RosMessage>(self) -> Self::Output;
}

#[derive(Debug, thiserror::Error)]
pub enum RegistryError {
    #[error("unknown message type '{0}' (see `acro topic types` for the registered ones)")]
    UnknownType(String),
    #[error(transparent)]
    Codec(#[from] codec::CodecError),
    #[error("value does not fit {type_name}: {reason}")]
    Value { type_name: String, reason: String },
}

macro_rules! registry {
    ($($ty:ty),* $(,)?) => {
        /// Every registered type's definition.
        pub fn all() -> Vec<&'static MsgDef> {
            vec![$(<$ty as RosMessage>::definition()),*]
        }

        /// Call `visitor` with the type named `type_name`.
        pub fn dispatch<V: MessageVisitor>(type_name: &str, visitor: V) -> Result<V::Output, RegistryError> {
            let (package, name) = split_type_name(type_name)
                .ok_or_else(|| RegistryError::UnknownType(type_name.to_string()))?;
            $(
                let def = <$ty as RosMessage>::definition();
                if def.package == package && def.name == name {
                    return Ok(visitor.visit::<$ty>());
                }
            )*
            Err(RegistryError::UnknownType(type_name.to_string()))
        }
    };
}

registry!(
    builtin_interfaces::Time,
    builtin_interfaces::Duration,
    std_msgs::Header,
    std_msgs::Bool,
    std_msgs::StringMsg,
    std_msgs::MultiArrayDimension,
    std_msgs::MultiArrayLayout,
    std_msgs::Float32MultiArray,
    std_msgs::Float64MultiArray,
    geometry_msgs::Vector3,
    geometry_msgs::Point,
    geometry_msgs::Quaternion,
    geometry_msgs::Pose,
    geometry_msgs::PoseArray,
    geometry_msgs::PoseWithCovariance,
    geometry_msgs::Twist,
    geometry_msgs::TwistWithCovariance,
    geometry_msgs::Transform,
    geometry_msgs::TransformStamped,
    sensor_msgs::JointState,
    sensor_msgs::Imu,
    nav_msgs::Odometry,
    grid_map_msgs::GridMapInfo,
    grid_map_msgs::GridMap,
    rosgraph_msgs::Clock,
    tf2_msgs::TFMessage,
    trajectory_msgs::JointTrajectory,
    trajectory_msgs::JointTrajectoryPoint,
    acrobotics_msgs::FootContacts,
    acrobotics_msgs::CourseEvent,
    acrobotics_msgs::BarkourScore,
    acrobotics_msgs::PolicyStatus,
    acrobotics_msgs::BridgeStatus,
    acrobotics_msgs::JointPdCommand,
);

/// Accepts `pkg/msg/Type`, `pkg/Type` and the DDS form `pkg::msg::dds_::Type_`.
pub fn split_type_name(type_name: &str) -> Option<(&str, &str)> {
    if let Some((package, rest)) = type_name.split_once("::msg::dds_::") {
        return Some((package, rest.strip_suffix('_')?));
    }
    let mut parts = type_name.split('/');
    match (parts.next(), parts.next(), parts.next(), parts.next()) {
        (Some(p), Some("msg"), Some(n), None) | (Some(p), Some(n), None, None) if !p.is_empty() && !n.is_empty() => Some((p, n)),
        _ => None,
    }
}

/// The definition of a registered type.
pub fn definition(type_name: &str) -> Result<&'static MsgDef, RegistryError> {
    struct Def;
    impl MessageVisitor for Def {
        type Output = &'static MsgDef;
        fn visit<M: RosMessage>(self) -> &'static MsgDef {
            M::definition()
        }
    }
    dispatch(type_name, Def)
}

/// Decode CDR bytes of `type_name` into a YAML value tree.
pub fn decode_to_value(type_name: &str, cdr: &[u8]) -> Result<serde_yaml_ng::Value, RegistryError> {
    struct Decode<'a>(&'a [u8]);
    impl MessageVisitor for Decode<'_> {
        type Output = Result<serde_yaml_ng::Value, RegistryError>;
        fn visit<M: RosMessage>(self) -> Self::Output {
            let message: M = codec::decode(self.0)?;
            to_value(&message)
        }
    }
    dispatch(type_name, Decode(cdr))?
}

/// Encode a YAML value tree (as `acro topic pub` takes it) into CDR bytes.
/// Fields left out keep their default values, as with `ros2 topic pub`.
pub fn encode_from_value(type_name: &str, value: &serde_yaml_ng::Value) -> Result<Vec<u8>, RegistryError> {
    struct Encode<'a>(&'a serde_yaml_ng::Value);
    impl MessageVisitor for Encode<'_> {
        type Output = Result<Vec<u8>, RegistryError>;
        fn visit<M: RosMessage>(self) -> Self::Output {
            let message: M = from_value(self.0)?;
            Ok(codec::encode(&message)?)
        }
    }
    dispatch(type_name, Encode(value))?
}

/// A message as YAML, in the style of `ros2 topic echo` (without the `---`).
pub fn to_yaml<M: RosMessage>(message: &M) -> String {
    serde_yaml_ng::to_string(message).unwrap_or_else(|e| format!("# cannot print {}: {e}\n", M::definition().ros_name()))
}

/// A message as a YAML value tree.
pub fn to_value<M: RosMessage>(message: &M) -> Result<serde_yaml_ng::Value, RegistryError> {
    serde_yaml_ng::to_value(message).map_err(|e| RegistryError::Value { type_name: M::definition().ros_name(), reason: e.to_string() })
}

/// A message from a (possibly partial) YAML value tree: missing fields take
/// their defaults, unknown fields are an error naming them.
pub fn from_value<M: RosMessage>(value: &serde_yaml_ng::Value) -> Result<M, RegistryError> {
    let type_name = M::definition().ros_name();
    let mut full = to_value(&M::default())?;
    merge_into(&mut full, value, "").map_err(|reason| RegistryError::Value { type_name: type_name.clone(), reason })?;
    serde_yaml_ng::from_value(full).map_err(|e| RegistryError::Value { type_name, reason: e.to_string() })
}

/// Overlay `patch` onto `base` (the type's default value tree), refusing
/// keys the type does not have.
fn merge_into(base: &mut serde_yaml_ng::Value, patch: &serde_yaml_ng::Value, path: &str) -> Result<(), String> {
    use serde_yaml_ng::Value;
    match (base, patch) {
        (Value::Mapping(base_map), Value::Mapping(patch_map)) => {
            for (key, patch_value) in patch_map {
                let name = key.as_str().unwrap_or("?");
                let field_path = if path.is_empty() { name.to_string() } else { format!("{path}.{name}") };
                match base_map.get_mut(key) {
                    Some(slot) => merge_into(slot, patch_value, &field_path)?,
                    None => return Err(format!("no field '{field_path}'")),
                }
            }
            Ok(())
        }
        (Value::Mapping(_), Value::Null) => Ok(()),
        (slot, patch_value) => {
            *slot = patch_value.clone();
            Ok(())
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_type_is_found_by_each_of_its_names() {
        for def in all() {
            for name in [def.ros_name(), def.dds_type_name(), format!("{}/{}", def.package, def.name)] {
                let found = definition(&name).unwrap();
                assert!(std::ptr::eq(found, def), "{name}");
            }
        }
        assert!(definition("sensor_msgs/msg/Nope").is_err());
        assert!(definition("JointState").is_err());
    }

    #[test]
    fn every_dependency_is_registered_and_named_in_the_text() {
        for def in all() {
            for dep in def.dependencies {
                assert!(definition(&dep.ros_name()).is_ok(), "{} needs {}", def.ros_name(), dep.ros_name());
                let short = format!("{}/{}", dep.package, dep.name);
                let mentioned = def.text.lines().any(|line| {
                    let field_type = line.split('#').next().unwrap_or("").split_whitespace().next().unwrap_or("");
                    let field_type = field_type.split('[').next().unwrap_or("");
                    field_type == short || (dep.package == def.package && field_type == dep.name)
                });
                assert!(mentioned, "{} lists {} but its .msg text does not use it", def.ros_name(), short);
            }
        }
    }

    #[test]
    fn partial_yaml_fills_defaults_and_refuses_unknown_fields() {
        let value: serde_yaml_ng::Value = serde_yaml_ng::from_str("{linear: {x: 0.5}}").unwrap();
        let twist: geometry_msgs::Twist = from_value(&value).unwrap();
        assert_eq!(twist.linear.x, 0.5);
        assert_eq!(twist.angular.z, 0.0);
        let bad: serde_yaml_ng::Value = serde_yaml_ng::from_str("{linear: {q: 1.0}}").unwrap();
        let err = from_value::<geometry_msgs::Twist>(&bad).unwrap_err().to_string();
        assert!(err.contains("linear.q"), "{err}");
    }

    #[test]
    fn schema_lists_each_dependency_once_after_the_separator() {
        let schema = nav_msgs::ODOMETRY.ros2msg_schema();
        assert!(schema.starts_with(nav_msgs::ODOMETRY.text.trim_end()));
        for dep in ["std_msgs/Header", "builtin_interfaces/Time", "geometry_msgs/Pose", "geometry_msgs/Quaternion"] {
            let marker = format!("{}\nMSG: {dep}\n", crate::definition::SCHEMA_SEPARATOR);
            assert_eq!(schema.matches(&marker).count(), 1, "{dep}");
        }
    }
}
