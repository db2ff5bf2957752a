//! `acro view`: a live view in Foxglove. It serves the Foxglove WebSocket
//! protocol with the official SDK (`foxglove` crate) and relays every DDS
//! topic of a registered type as the CDR bytes that arrived, with its full
//! `ros2msg` schema: the channel form our bags use, so Foxglove decodes
//! them itself. Beside them it adds `/acro/scene` (`scene`): the terrain,
//! the goals, the elevation map and the foot contacts. The robot is the
//! relayed `/robot_description` and `/tf`, which Foxglove's 3D panel draws
//! as it does from a ROS 2 system.
//!
//! Foxglove's WebSocket has no latching, so what DDS keeps for late joiners
//! (transient-local topics, and the terrain) is sent again to each client
//! that subscribes.

pub mod scene;
pub mod subprotocol;

use acro_msgs::acrobotics_msgs::FootContacts;
use acro_msgs::geometry_msgs::PoseArray;
use acro_msgs::grid_map_msgs::GridMap;
use acro_msgs::nav_msgs::Odometry;
use acro_node::AcroNode;
use acro_node::raw::{RawAdapter, RawCdr};
use acro_node::tap::{Tap, rtps_nanos};
use acro_robot::{Foot, RobotModel};
use acro_terrain::Terrain;
use anyhow::{Context as _, Result};
use foxglove::messages::{SceneEntity, SceneUpdate};
use foxglove::websocket::{ChannelView, Client, ServerListener};
use foxglove::{Channel, ChannelBuilder, ChannelId, PartialMetadata, RawChannel, Schema, SinkId, WebSocketServer};
use ros2_client::dds::rustdds::no_key::SimpleDataReader;
use std::collections::BTreeMap;
use std::io::Write;
use std::sync::{Arc, mpsc};
use std::time::{Duration, Instant};

/// The scene's own channel.
pub const SCENE_TOPIC: &str = "/acro/scene";

pub struct ViewOptions {
    pub host: String,
    /// 0 picks a free port (printed at start).
    pub port: u16,
    /// Stop after this long (default: until Ctrl-C).
    pub duration: Option<Duration>,
    /// The terrain the robot is on (the sim's course or lane).
    pub terrain: Terrain,
}

/// What the scene draws from a relayed topic, chosen by its type.
#[derive(Debug, Clone, Copy, PartialEq)]
enum SceneRole {
    Goals,
    ElevationMap,
    FootContacts,
    /// The base pose, which places the height scan (not drawn itself).
    Odometry,
}

impl SceneRole {
    /// By type; a PoseArray only on a goals topic (the sim's contact
    /// points are PoseArrays too).
    fn of(topic: &str, type_name: &str) -> Option<SceneRole> {
        match type_name {
            "geometry_msgs/msg/PoseArray" if topic.ends_with("/goals") => Some(SceneRole::Goals),
            "grid_map_msgs/msg/GridMap" => Some(SceneRole::ElevationMap),
            "acrobotics_msgs/msg/FootContacts" => Some(SceneRole::FootContacts),
            "nav_msgs/msg/Odometry" => Some(SceneRole::Odometry),
            _ => None,
        }
    }

    /// How often the scene redraws it: often enough to watch, far below
    /// the sensor rates (the relayed topics themselves go at full rate).
    fn interval(self) -> Duration {
        match self {
            SceneRole::Goals => Duration::ZERO,
            SceneRole::ElevationMap => Duration::from_millis(200),
            SceneRole::FootContacts => Duration::from_millis(40),
            SceneRole::Odometry => Duration::ZERO,
        }
    }
}

struct Relayed {
    reader: SimpleDataReader<RawCdr, RawAdapter>,
    channel: Arc<RawChannel>,
    /// The newest message of a latched (transient-local) topic, for late subscribers.
    latched: Option<Option<Vec<u8>>>,
    role: Option<SceneRole>,
    last_drawn: Option<Instant>,
    count: u64,
    /// Messages the scene could not draw (still relayed as they came); the
    /// first is logged with its reason, all are counted in the stop table.
    undrawable: u64,
}

/// Sends each new subscription to the relay loop; the loop answers it
/// with what a late joiner would get from DDS.
struct Subscriptions(std::sync::Mutex<mpsc::Sender<(Option<SinkId>, ChannelId)>>);

impl ServerListener for Subscriptions {
    fn on_subscribe(&self, client: Client, channel: ChannelView) {
        if let Ok(sender) = self.0.lock() {
            let _ = sender.send((client.sink_id(), channel.id()));
        }
    }
}

pub async fn view(node: &mut AcroNode, options: ViewOptions) -> Result<()> {
    let (subscribed, subscriptions) = mpsc::channel();
    // The SDK's server on a loopback port of its own, behind the front that
    // also takes the old subprotocol name (`subprotocol`).
    let server = WebSocketServer::new()
        .name("acro view")
        .bind("127.0.0.1", 0)
        .listener(Arc::new(Subscriptions(std::sync::Mutex::new(subscribed))))
        .start()
        .await
        .context("Foxglove WebSocket server on a loopback port")?;
    let port = subprotocol::serve_front(&options.host, options.port, std::net::SocketAddr::from(([127, 0, 0, 1], server.port())))
        .await
        .with_context(|| format!("Foxglove WebSocket on {}:{}", options.host, options.port))?;
    println!(
        "acro view: Foxglove WebSocket on ws://{}:{port} ({} and {}: the Foxglove app, Lichtblick; Open connection → Foxglove WebSocket; layout: launch_configs/foxglove_layout.json)",
        options.host,
        subprotocol::SDK_V1,
        subprotocol::LEGACY_V1
    );
    std::io::stdout().flush()?;

    let feet: Vec<Foot> = RobotModel::anymal_c().feet();
    let scene_channel: Channel<SceneUpdate> = ChannelBuilder::new(SCENE_TOPIC).build();
    let terrain = scene::terrain(&options.terrain);
    // The scene's latched part: the terrain and the newest goals.
    let mut goals: Option<SceneEntity> = None;
    // The newest base pose (position, yaw), for the height scan.
    let mut base: Option<([f64; 3], f64)> = None;
    let mut tap = Tap::new(node)?;
    let mut relayed: BTreeMap<String, Relayed> = BTreeMap::new();
    let stop_at = options.duration.map(|d| Instant::now() + d);
    let mut last_discovery = Instant::now() - Duration::from_secs(10);
    scene_channel.log(&scene::update(vec![terrain.clone()]));
    loop {
        if acro_node::shutdown_requested() || stop_at.is_some_and(|t| Instant::now() >= t) {
            break;
        }
        if last_discovery.elapsed() > Duration::from_millis(500) {
            last_discovery = Instant::now();
            let (tapped, unregistered) = tap.discover(node, |topic| topic != SCENE_TOPIC)?;
            for topic in unregistered {
                tracing::warn!("{}: type {} is not registered (no ros2msg schema to send); not relayed", topic.topic, topic.type_name);
            }
            for topic in tapped {
                let ros_name = topic.definition.ros_name();
                let channel = ChannelBuilder::new(&topic.name)
                    .message_encoding("cdr")
                    .schema(Schema::new(ros_name.clone(), "ros2msg", topic.definition.ros2msg_schema().into_bytes()))
                    .build_raw()
                    .with_context(|| format!("Foxglove channel {}", topic.name))?;
                tracing::info!("relaying {} [{ros_name}]", topic.name);
                let role = SceneRole::of(&topic.name, &ros_name).filter(|role| !relayed.values().any(|r| r.role == Some(*role)));
                relayed.insert(topic.name, Relayed { reader: topic.reader, channel, latched: topic.transient_local.then_some(None), role, last_drawn: None, count: 0, undrawable: 0 });
            }
        }
        while let Ok((sink, subscribed_to)) = subscriptions.try_recv() {
            if subscribed_to == scene_channel.id() {
                scene_channel.log_to_sink(&scene::update(std::iter::once(terrain.clone()).chain(goals.clone()).collect()), sink);
            } else if let Some(Relayed { latched: Some(Some(message)), channel, .. }) = relayed.values().find(|r| r.channel.id() == subscribed_to) {
                channel.log_to_sink(message, sink);
            }
        }
        let mut took = 0;
        for (topic, r) in relayed.iter_mut() {
            while let Ok(Some(sample)) = r.reader.try_take_one() {
                let log_time = rtps_nanos(sample.receive_instant);
                let data = sample.into_value().0;
                r.channel.log_with_meta(&data, PartialMetadata { log_time: Some(log_time) });
                r.count += 1;
                took += 1;
                if let Some(latched) = &mut r.latched {
                    *latched = Some(data.clone());
                }
                let Some(role) = r.role else { continue };
                if r.last_drawn.is_some_and(|t| t.elapsed() < role.interval()) {
                    continue;
                }
                r.last_drawn = Some(Instant::now());
                match draw(role, &data, &feet, &mut base) {
                    Ok(entities) => {
                        if role == SceneRole::Goals {
                            goals = entities.first().cloned();
                        }
                        if !entities.is_empty() {
                            scene_channel.log(&scene::update(entities));
                        }
                    }
                    // Malformed for the scene: still relayed as it came.
                    Err(e) => {
                        if r.undrawable == 0 {
                            tracing::warn!("{topic}: not drawn in the scene: {e}");
                        }
                        r.undrawable += 1;
                    }
                }
            }
        }
        if took == 0 {
            tokio::time::sleep(Duration::from_millis(1)).await;
        }
    }
    println!("{:<32} {:>9} {:>11}", "topic", "relayed", "not_drawn");
    for (topic, r) in &relayed {
        println!("{topic:<32} {:>9} {:>11}", r.count, r.undrawable);
    }
    server.stop().wait().await;
    Ok(())
}

/// The scene entities a message redraws; odometry only moves `base`.
fn draw(role: SceneRole, cdr: &[u8], feet: &[Foot], base: &mut Option<([f64; 3], f64)>) -> Result<Vec<SceneEntity>> {
    Ok(match role {
        SceneRole::Odometry => {
            let odometry = acro_msgs::decode::<Odometry>(cdr)?;
            let (p, q) = (&odometry.pose.pose.position, &odometry.pose.pose.orientation);
            *base = Some(([p.x, p.y, p.z], acro_obs::roll_pitch_yaw([q.x, q.y, q.z, q.w])[2]));
            Vec::new()
        }
        SceneRole::Goals => vec![scene::goals(&acro_msgs::decode::<PoseArray>(cdr)?)],
        SceneRole::ElevationMap => {
            let message = acro_msgs::decode::<GridMap>(cdr)?;
            let grid = acro_robot_io::grid_from_message(&message)?;
            let mut entities = vec![scene::elevation_map(&grid, &message.header.frame_id, &message.header.stamp)];
            if let Some((position, yaw)) = *base {
                entities.push(scene::height_scan(&grid, position, yaw, &message.header.frame_id, &message.header.stamp));
            }
            entities
        }
        SceneRole::FootContacts => scene::foot_contacts(&acro_msgs::decode::<FootContacts>(cdr)?, feet),
    })
}

#[cfg(test)]
mod tests {
    use super::SceneRole;

    #[test]
    fn scene_roles_come_from_the_type_and_for_goals_the_topic() {
        assert_eq!(SceneRole::of("/course/goals", "geometry_msgs/msg/PoseArray"), Some(SceneRole::Goals));
        assert_eq!(SceneRole::of("/foot_contacts/points", "geometry_msgs/msg/PoseArray"), None);
        assert_eq!(SceneRole::of("/acro/elevation_map", "grid_map_msgs/msg/GridMap"), Some(SceneRole::ElevationMap));
        assert_eq!(SceneRole::of("/robot/foot_contacts", "acrobotics_msgs/msg/FootContacts"), Some(SceneRole::FootContacts));
        assert_eq!(SceneRole::of("/joint_states", "sensor_msgs/msg/JointState"), None);
        assert_eq!(SceneRole::of("/odometry", "nav_msgs/msg/Odometry"), Some(SceneRole::Odometry));
    }
}
