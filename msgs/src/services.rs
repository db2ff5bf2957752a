//! The service types our nodes serve: ros2-client's parameter services
//! (`rcl_interfaces/srv/*`). Only their definitions live here, for the
//! RIHS01 hashes that ROS 2 tools read from each service endpoint; the
//! request and response structs are ros2-client's.

use crate::MsgDef;

/// The static description of one service type: its `.srv` text and the
/// message types each half uses directly.
#[derive(Debug)]
pub struct SrvDef {
    /// The package, `rcl_interfaces`.
    pub package: &'static str,
    /// The service's name, `GetParameters`.
    pub name: &'static str,
    /// The `.srv` file as shipped in `msgs/defs/<package>/srv/<name>.srv`.
    pub text: &'static str,
    /// The message types the request's fields use directly.
    pub request_dependencies: &'static [&'static MsgDef],
    /// The message types the response's fields use directly.
    pub response_dependencies: &'static [&'static MsgDef],
}

/// The request or the response of a service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Half {
    /// What a client sends (`<Name>_Request`).
    Request,
    /// What the server answers (`<Name>_Response`).
    Response,
}

impl Half {
    fn suffix(self) -> &'static str {
        match self {
            Half::Request => "Request",
            Half::Response => "Response",
        }
    }
}

impl SrvDef {
    /// `pkg/srv/Name_Request` or `pkg/srv/Name_Response`, the half's type name
    /// in a type description.
    pub fn ros_name(&self, half: Half) -> String {
        format!("{}/srv/{}_{}", self.package, self.name, half.suffix())
    }

    /// `pkg::srv::dds_::Name_Request_`, the half's type name on the wire.
    pub fn dds_type_name(&self, half: Half) -> String {
        format!("{}::srv::dds_::{}_{}_", self.package, self.name, half.suffix())
    }

    /// The half's fields: the `.srv` text before or after its `---` line.
    pub fn text(&self, half: Half) -> &'static str {
        let mut parts = self.text.splitn(2, "\n---");
        let request = parts.next().unwrap_or("");
        match half {
            Half::Request => request,
            Half::Response => parts.next().unwrap_or(""),
        }
    }

    /// The message types the half's fields use directly.
    pub fn dependencies(&self, half: Half) -> &'static [&'static MsgDef] {
        match half {
            Half::Request => self.request_dependencies,
            Half::Response => self.response_dependencies,
        }
    }
}

/// Declares a message definition that only descriptions need (no struct).
macro_rules! definition_only {
    ($def:ident, $pkg:literal, $name:literal, [$($dep:path),* $(,)?]) => {
        #[doc = concat!("`", $pkg, "/msg/", $name, "`, for the services' type descriptions.")]
        pub static $def: MsgDef = MsgDef {
            package: $pkg,
            name: $name,
            text: include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/defs/", $pkg, "/msg/", $name, ".msg")),
            dependencies: &[$(&$dep),*],
        };
    };
}

macro_rules! service {
    ($def:ident, $name:literal, [$($request:path),* $(,)?], [$($response:path),* $(,)?]) => {
        #[doc = concat!("`rcl_interfaces/srv/", $name, "`.")]
        pub static $def: SrvDef = SrvDef {
            package: "rcl_interfaces",
            name: $name,
            text: include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/defs/rcl_interfaces/srv/", $name, ".srv")),
            request_dependencies: &[$(&$request),*],
            response_dependencies: &[$(&$response),*],
        };
    };
}

definition_only!(PARAMETER_VALUE, "rcl_interfaces", "ParameterValue", []);
definition_only!(PARAMETER, "rcl_interfaces", "Parameter", [PARAMETER_VALUE]);
definition_only!(FLOATING_POINT_RANGE, "rcl_interfaces", "FloatingPointRange", []);
definition_only!(INTEGER_RANGE, "rcl_interfaces", "IntegerRange", []);
definition_only!(PARAMETER_DESCRIPTOR, "rcl_interfaces", "ParameterDescriptor", [FLOATING_POINT_RANGE, INTEGER_RANGE]);
definition_only!(SET_PARAMETERS_RESULT, "rcl_interfaces", "SetParametersResult", []);
definition_only!(LIST_PARAMETERS_RESULT, "rcl_interfaces", "ListParametersResult", []);
definition_only!(LOG, "rcl_interfaces", "Log", [crate::types::builtin_interfaces::TIME]);
definition_only!(PARAMETER_EVENT, "rcl_interfaces", "ParameterEvent", [crate::types::builtin_interfaces::TIME, PARAMETER]);

/// The topics every node publishes from inside ros2-client (`/rosout` and
/// `/parameter_events`) carry these types: no struct of ours writes them,
/// but their endpoints announce a type hash like every other.
pub fn node_topic_types() -> [&'static MsgDef; 2] {
    [&LOG, &PARAMETER_EVENT]
}

service!(LIST_PARAMETERS, "ListParameters", [], [LIST_PARAMETERS_RESULT]);
service!(GET_PARAMETERS, "GetParameters", [], [PARAMETER_VALUE]);
service!(GET_PARAMETER_TYPES, "GetParameterTypes", [], []);
service!(SET_PARAMETERS, "SetParameters", [PARAMETER], [SET_PARAMETERS_RESULT]);
service!(SET_PARAMETERS_ATOMICALLY, "SetParametersAtomically", [PARAMETER], [SET_PARAMETERS_RESULT]);
service!(DESCRIBE_PARAMETERS, "DescribeParameters", [], [PARAMETER_DESCRIPTOR]);

/// Every service type a node of ours serves (ros2-client's parameter
/// services, which every node starts).
pub fn all() -> [&'static SrvDef; 6] {
    [&LIST_PARAMETERS, &GET_PARAMETERS, &GET_PARAMETER_TYPES, &SET_PARAMETERS, &SET_PARAMETERS_ATOMICALLY, &DESCRIBE_PARAMETERS]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_srv_text_splits_at_its_dashes() {
        assert_eq!(GET_PARAMETERS.text(Half::Request).lines().filter(|l| !l.trim().is_empty() && !l.starts_with('#')).collect::<Vec<_>>(), ["string[] names"]);
        assert!(GET_PARAMETERS.text(Half::Response).contains("ParameterValue[] values"));
        assert!(!GET_PARAMETERS.text(Half::Response).contains("string[] names"));
        assert_eq!(GET_PARAMETERS.dds_type_name(Half::Response), "rcl_interfaces::srv::dds_::GetParameters_Response_");
        assert_eq!(SET_PARAMETERS.ros_name(Half::Request), "rcl_interfaces/srv/SetParameters_Request");
    }
}
