//! `acro param list NODE` / `acro param get NODE NAME`, through the node's
//! ROS 2 parameter services (what `ros2 param` calls).

use acro_node::AcroNode;
use anyhow::{Context, Result, bail};
use clap::Subcommand;
use ros2_client::rcl_interfaces::{GetParametersRequest, GetParametersResponse, ListParametersRequest, ListParametersResponse};
use ros2_client::{Name, ParameterValue, ServiceMapping, ServiceTypeName};
use std::time::Duration;

#[derive(Debug, Clone, Subcommand)]
pub enum ParamCommand {
    /// Names of a node's parameters.
    List {
        /// Fully qualified node name, e.g. /sim_driver.
        node: String,
        #[arg(long, default_value_t = 10.0)]
        timeout: f64,
    },
    /// One parameter's value.
    Get {
        node: String,
        name: String,
        #[arg(long, default_value_t = 10.0)]
        timeout: f64,
    },
}

fn service_name(node: &str, service: &str) -> Result<Name> {
    let (namespace, base) = match node.rsplit_once('/') {
        Some(("", base)) => ("/", base),
        Some((namespace, base)) => (namespace, base),
        None => ("/", node),
    };
    let full = format!("{}/{base}", namespace.trim_end_matches('/'));
    Name::new(&full, service).map_err(|e| anyhow::anyhow!("bad node name '{node}': {e:?}"))
}

async fn call<Req, Resp>(node: &mut AcroNode, target: &str, service: &str, type_name: &str, request: Req, timeout: f64) -> Result<Resp>
where
    Req: ros2_client::Message + Clone + 'static,
    Resp: ros2_client::Message + 'static,
{
    let qos = acro_node::PresetProfile::profile(acro_node::QosPreset::Default);
    let client = node
        .ros_node()
        .create_client::<Req, Resp>(ServiceMapping::Enhanced, &service_name(target, service)?, &ServiceTypeName::new("rcl_interfaces", type_name), qos.clone(), qos)
        .map_err(|e| anyhow::anyhow!("cannot create {service} client: {e:?}"))?;
    let deadline = Duration::from_secs_f64(timeout);
    tokio::time::timeout(deadline, async {
        client.wait_for_service(node.ros_node()).await;
        client.async_call_service(request).await.map_err(|e| anyhow::anyhow!("{service} call failed: {e:?}"))
    })
    .await
    .with_context(|| format!("node {target} did not answer {service} within {timeout} s"))?
}

pub async fn run(command: ParamCommand, node: &mut AcroNode) -> Result<()> {
    match command {
        ParamCommand::List { node: target, timeout } => {
            let request = ListParametersRequest { prefixes: vec![], depth: 0 };
            let response: ListParametersResponse = call(node, &target, "list_parameters", "ListParameters", request, timeout).await?;
            let mut names = response.result.names;
            names.sort();
            for name in names {
                println!("  {name}");
            }
            Ok(())
        }
        ParamCommand::Get { node: target, name, timeout } => {
            let request = GetParametersRequest { names: vec![name.clone()] };
            let response: GetParametersResponse = call(node, &target, "get_parameters", "GetParameters", request, timeout).await?;
            let Some(raw) = response.values.into_iter().next() else { bail!("{target} returned no value for {name}") };
            match ParameterValue::from(raw) {
                ParameterValue::NotSet => bail!("Parameter not set: {name}"),
                ParameterValue::Boolean(v) => println!("Boolean value is: {v}"),
                ParameterValue::Integer(v) => println!("Integer value is: {v}"),
                ParameterValue::Double(v) => println!("Double value is: {v:?}"),
                ParameterValue::String(v) => println!("String value is: {v}"),
                ParameterValue::ByteArray(v) => println!("Byte values are: {v:?}"),
                ParameterValue::BooleanArray(v) => println!("Boolean values are: {v:?}"),
                ParameterValue::IntegerArray(v) => println!("Integer values are: {v:?}"),
                ParameterValue::DoubleArray(v) => println!("Double values are: {v:?}"),
                ParameterValue::StringArray(v) => println!("String values are: {v:?}"),
            }
            Ok(())
        }
    }
}
