//! The log on `/rosout`, as rclcpp puts it there: every `tracing` event a
//! node process logs becomes an `rcl_interfaces/msg/Log` (level mapped as
//! rclcpp maps its severities, the node's logger name, file and line), so
//! `ros2 topic echo /rosout` and rqt_console show our nodes' lines. Lines
//! logged before the node exists (a model's load warning, say) are kept and
//! sent once it does.
//!
//! A `tracing_subscriber` layer: register [`RosoutLayer`] beside the fmt
//! layer; [`AcroNode::new`](crate::AcroNode::new) attaches the node's
//! `/rosout` writer (ros2-client's, transient-local depth 1000 as rcl's).

use ros2_client::Publisher;
use ros2_client::log::Log;
use std::sync::{Arc, Mutex};
use tracing::field::{Field, Visit};

/// Lines kept before a node exists.
const EARLY_LINES: usize = 256;

struct Sink {
    writer: Option<(Arc<Option<Publisher<Log>>>, String)>,
    early: Vec<Log>,
}

static SINK: Mutex<Sink> = Mutex::new(Sink { writer: None, early: Vec::new() });

thread_local! {
    /// Set while publishing a line: what DDS logs then is not sent again.
    static SENDING: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// rcl_interfaces/msg/Log levels (DEBUG 10 .. FATAL 50); tracing's TRACE is DEBUG, as rclcpp has no lower.
fn level(level: &tracing::Level) -> u8 {
    match *level {
        tracing::Level::TRACE | tracing::Level::DEBUG => 10,
        tracing::Level::INFO => 20,
        tracing::Level::WARN => 30,
        tracing::Level::ERROR => 40,
    }
}

/// The logger name rclcpp gives a node: its namespace and name, dotted (`/acro/policy` → `acro.policy`).
pub fn logger_name(fully_qualified: &str) -> String {
    fully_qualified.trim_start_matches('/').replace('/', ".")
}

fn send(sink: &Sink, line: Log) {
    if let Some((writer, _)) = &sink.writer
        && let Some(publisher) = writer.as_ref()
    {
        SENDING.with(|s| s.set(true));
        let _ = publisher.publish(line);
        SENDING.with(|s| s.set(false));
    }
}

/// Starts sending to `writer` as `fully_qualified` (the node's name), with the lines kept so far.
pub(crate) fn attach(writer: Arc<Option<Publisher<Log>>>, fully_qualified: &str) {
    let mut sink = SINK.lock().unwrap_or_else(|p| p.into_inner());
    let name = logger_name(fully_qualified);
    sink.writer = Some((writer, name.clone()));
    for mut line in std::mem::take(&mut sink.early) {
        line.name = name.clone();
        send(&sink, line);
    }
}

/// Stops sending (the node is closing).
pub(crate) fn detach() {
    SINK.lock().unwrap_or_else(|p| p.into_inner()).writer = None;
}

#[derive(Default)]
struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        use std::fmt::Write;
        if field.name() == "message" {
            let _ = write!(self.0, "{value:?}");
        } else {
            let _ = write!(self.0, " {}={value:?}", field.name());
        }
    }

    fn record_str(&mut self, field: &Field, value: &str) {
        if field.name() == "message" {
            self.0.push_str(value);
        } else {
            self.record_debug(field, &value);
        }
    }
}

/// The layer that sends every event it sees to `/rosout`.
pub struct RosoutLayer;

impl<S: tracing::Subscriber> tracing_subscriber::Layer<S> for RosoutLayer {
    fn on_event(&self, event: &tracing::Event<'_>, _: tracing_subscriber::layer::Context<'_, S>) {
        let meta = event.metadata();
        // DDS's own lines while it sends one of ours would loop.
        if SENDING.with(|s| s.get()) || meta.target().starts_with("rustdds") || meta.target().starts_with("ros2_client") {
            return;
        }
        let mut message = Message::default();
        event.record(&mut message);
        let mut sink = SINK.lock().unwrap_or_else(|p| p.into_inner());
        let name = sink.writer.as_ref().map(|(_, n)| n.clone()).unwrap_or_default();
        let line = Log {
            stamp: ros2_client::builtin_interfaces::Time::now(),
            level: level(meta.level()),
            name,
            msg: message.0,
            file: meta.file().unwrap_or("").to_string(),
            function: meta.module_path().unwrap_or("").to_string(),
            line: meta.line().unwrap_or(0),
        };
        if sink.writer.is_some() {
            send(&sink, line);
        } else if sink.early.len() < EARLY_LINES {
            sink.early.push(line);
        }
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn logger_names_are_dotted_as_rclcpp_makes_them() {
        assert_eq!(super::logger_name("/acro/policy"), "acro.policy");
        assert_eq!(super::logger_name("/sim_driver"), "sim_driver");
    }
}
