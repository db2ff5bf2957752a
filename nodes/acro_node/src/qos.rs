//! The three QoS profiles the SPEC uses (section 4), spelled out because
//! ros2-client's defaults are not ROS's.

use ros2_client::QosProfile;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};

/// A sensor writer's history: 500 ms at 200 Hz.
pub const SENSOR_WRITER_DEPTH: usize = 100;

/// The presets are named in the core's topic table; the DDS profiles are here.
pub use acro_robot_io::topics::QosPreset;

/// The DDS QoS of a preset.
pub trait PresetProfile {
    /// The profile a subscription uses.
    fn profile(self) -> QosProfile;
    /// The profile a publisher uses.
    fn publisher_profile(self) -> QosProfile;
}

/// A preset by the name the tools' `--qos` flag takes.
pub fn preset_named(name: &str) -> Option<QosPreset> {
    match name {
        "sensor" | "sensor_data" => Some(QosPreset::SensorData),
        "command" => Some(QosPreset::Command),
        "latched" => Some(QosPreset::Latched),
        "default" => Some(QosPreset::Default),
        _ => None,
    }
}

impl PresetProfile for QosPreset {
    fn profile(self) -> QosProfile {
        let reliable = Reliability::Reliable { when_full: WhenFull::Wait(std::time::Duration::from_millis(100)) };
        let base = QosProfile::subscription_default();
        match self {
            QosPreset::SensorData => base.reliability(Reliability::BestEffort).durability(Durability::Volatile).history(History::KeepLast { depth: 5 }),
            QosPreset::Command => base.reliability(reliable).durability(Durability::Volatile).history(History::KeepLast { depth: 1 }),
            QosPreset::Latched => base.reliability(reliable).durability(Durability::TransientLocal).history(History::KeepLast { depth: 1 }),
            QosPreset::Default => base.reliability(reliable).durability(Durability::Volatile).history(History::KeepLast { depth: 10 }),
        }
    }

    /// The profile a publisher uses: the same, except that a sensor stream's
    /// writer keeps SENSOR_WRITER_DEPTH samples. Its history is the only buffer between a
    /// write and the DDS event loop's send, and a best-effort sample evicted
    /// before it is sent is lost: recording the sim at full rate while
    /// training shared the 2 cores lost 7 of 5900 samples per 200 Hz topic at
    /// depth 5, none at 50 in 3 runs (tests/bag_no_loss.rs); 100 leaves room for
    /// this VM's longer stalls. Readers keep 5.
    fn publisher_profile(self) -> QosProfile {
        match self {
            QosPreset::SensorData => self.profile().history(History::KeepLast { depth: SENSOR_WRITER_DEPTH }),
            _ => self.profile(),
        }
    }
}
