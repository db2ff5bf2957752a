//! Our RIHS01 type hashes against the ones ROS 2 ships: every registered
//! type that has a type description in the Kilted wheels the set-up
//! installs (`.venv/share/<pkg>/msg/<Type>.json`, written by
//! rosidl_generator_type_description) hashes to the same string.

mod support;

use support::repo_root;

#[test]
fn every_type_the_ros_2_wheels_describe_hashes_as_they_do() {
    let share = repo_root().join(".venv/share");
    let mut compared = Vec::new();
    // The registered types, and the two that ros2-client's own endpoints carry (/rosout, /parameter_events).
    for def in acro_msgs::registry::all().into_iter().chain(acro_msgs::services::node_topic_types()) {
        let file = share.join(def.package).join("msg").join(format!("{}.json", def.name));
        let Ok(text) = std::fs::read_to_string(&file) else { continue };
        let json: serde_json::Value = serde_json::from_str(&text).unwrap();
        let shipped = json["type_hashes"].as_array().unwrap().iter().find(|h| h["type_name"] == def.ros_name().as_str()).unwrap_or_else(|| panic!("{} lists no hash of its own type", file.display()));
        assert_eq!(acro_msgs::type_hash::type_hash(def), shipped["hash_string"].as_str().unwrap(), "{}: our description\n{}", def.ros_name(), acro_msgs::type_hash::type_description_json(def));
        compared.push(def.ros_name());
    }
    // Everything but our own packages (acrobotics_msgs, grid_map_msgs) has a wheel.
    assert!(compared.len() >= 20, "only {} types compared: {compared:?}", compared.len());
    for node_topic_type in ["rcl_interfaces/msg/Log", "rcl_interfaces/msg/ParameterEvent"] {
        assert!(compared.iter().any(|name| name == node_topic_type), "{node_topic_type} not compared: {compared:?}");
    }
}

/// The parameter services every node serves: each half hashes as the
/// wheel's `rcl_interfaces/srv/<Name>.json` lists it (what rclpy announces
/// on its request readers and reply writers).
#[test]
fn every_parameter_service_half_hashes_as_the_wheels_describe_it() {
    use acro_msgs::services::Half;
    let share = repo_root().join(".venv/share");
    for srv in acro_msgs::services::all() {
        let file = share.join(srv.package).join("srv").join(format!("{}.json", srv.name));
        let text = std::fs::read_to_string(&file).unwrap_or_else(|e| panic!("{}: {e} (the set-up installs the rcl_interfaces wheel)", file.display()));
        let json: serde_json::Value = serde_json::from_str(&text).unwrap();
        for half in [Half::Request, Half::Response] {
            let name = srv.ros_name(half);
            let shipped = json["type_hashes"].as_array().unwrap().iter().find(|h| h["type_name"] == name.as_str()).unwrap_or_else(|| panic!("{} lists no hash of {name}", file.display()));
            assert_eq!(
                acro_msgs::type_hash::service_half_hash(srv, half),
                shipped["hash_string"].as_str().unwrap(),
                "{name}: our description\n{}",
                acro_msgs::type_hash::service_half_description_json(srv, half)
            );
        }
    }
}
