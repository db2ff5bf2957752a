use super::ros_message;
use serde::{Deserialize, Serialize};

/// ROS time: seconds and nanoseconds since the epoch (or since sim start).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}
ros_message!(Time, TIME, "builtin_interfaces", []);

impl Time {
    pub const ZERO: Time = Time { sec: 0, nanosec: 0 };

    /// From nanoseconds; negative times keep `nanosec` in [0, 1e9).
    pub fn from_nanos(nanos: i64) -> Time {
        Time { sec: nanos.div_euclid(1_000_000_000) as i32, nanosec: nanos.rem_euclid(1_000_000_000) as u32 }
    }

    pub fn to_nanos(self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }

    pub fn from_secs_f64(seconds: f64) -> Time {
        Time::from_nanos((seconds * 1e9).round() as i64)
    }

    pub fn as_secs_f64(self) -> f64 {
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

/// A span of ROS time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize)]
pub struct Duration {
    pub sec: i32,
    pub nanosec: u32,
}
ros_message!(Duration, DURATION, "builtin_interfaces", []);

impl Duration {
    pub fn from_nanos(nanos: i64) -> Duration {
        let t = Time::from_nanos(nanos);
        Duration { sec: t.sec, nanosec: t.nanosec }
    }

    pub fn to_nanos(self) -> i64 {
        self.sec as i64 * 1_000_000_000 + self.nanosec as i64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn negative_time_keeps_nanosec_positive() {
        // The .msg comment's own example: -1.7 s is {sec: -2, nanosec: 3e8}.
        let t = Time::from_secs_f64(-1.7);
        assert_eq!(t, Time { sec: -2, nanosec: 300_000_000 });
        assert_eq!(t.to_nanos(), -1_700_000_000);
    }
}
