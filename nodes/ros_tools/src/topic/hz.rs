use acro_msgs::{RosMessage, registry};
use acro_node::AcroNode;
use anyhow::Result;
use clap::Args;
use std::collections::VecDeque;
use std::time::{Duration, Instant};

#[derive(Debug, Clone, Args)]
pub struct HzArgs {
    pub topic: String,
    #[arg(long = "type")]
    pub type_name: Option<String>,
    /// Number of most recent periods the statistics cover.
    #[arg(short, long, default_value_t = 10_000)]
    pub window: usize,
    /// Stop after this many seconds (default: run until Ctrl-C).
    #[arg(long)]
    pub duration: Option<f64>,
    #[arg(long, default_value_t = 10.0)]
    pub wait: f64,
}

/// Rate statistics over a window of arrival periods.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateStats {
    pub average_rate: f64,
    pub min_period: f64,
    pub max_period: f64,
    pub std_dev: f64,
    pub window: usize,
}

pub fn rate_stats(periods: &VecDeque<f64>) -> Option<RateStats> {
    if periods.is_empty() {
        return None;
    }
    let n = periods.len() as f64;
    let mean = periods.iter().sum::<f64>() / n;
    let variance = periods.iter().map(|p| (p - mean).powi(2)).sum::<f64>() / n;
    Some(RateStats {
        average_rate: if mean > 0.0 { 1.0 / mean } else { f64::INFINITY },
        min_period: periods.iter().copied().fold(f64::INFINITY, f64::min),
        max_period: periods.iter().copied().fold(0.0, f64::max),
        std_dev: variance.sqrt(),
        // ros2 topic hz counts messages in the window, one more than periods.
        window: periods.len() + 1,
    })
}

pub async fn run(node: &mut AcroNode, args: HzArgs) -> Result<()> {
    super::check_positive("--wait", args.wait)?;
    if args.window < 1 {
        anyhow::bail!("--window must be at least 1");
    }
    let type_name = super::resolve_type(node, &args.topic, args.type_name.clone(), Duration::from_secs_f64(args.wait)).await?;
    tokio::time::sleep(Duration::from_millis(200)).await;
    struct Hz<'a> {
        node: &'a mut AcroNode,
        args: &'a HzArgs,
    }
    impl<'a> registry::MessageVisitor for Hz<'a> {
        type Output = futures::future::LocalBoxFuture<'a, Result<()>>;
        fn visit<M: RosMessage>(self) -> Self::Output {
            Box::pin(async move {
                let qos = self.node.compatible_subscription_qos(&self.args.topic);
                let sub = self.node.subscribe_with_profile::<M>(&self.args.topic, qos)?;
                let stop = self.args.duration.map(|d| tokio::time::Instant::now() + Duration::from_secs_f64(d));
                let mut report = tokio::time::interval(Duration::from_secs(1));
                report.tick().await;
                let mut last: Option<Instant> = None;
                let mut periods = VecDeque::new();
                loop {
                    let until_stop = async {
                        match stop {
                            Some(at) => tokio::time::sleep_until(at).await,
                            None => futures::future::pending().await,
                        }
                    };
                    tokio::select! {
                        _ = sub.recv() => {
                            let now = Instant::now();
                            if let Some(previous) = last.replace(now) {
                                periods.push_back((now - previous).as_secs_f64());
                                if periods.len() > self.args.window {
                                    periods.pop_front();
                                }
                            }
                        }
                        _ = report.tick() => print_stats(&periods),
                        _ = until_stop => { print_stats(&periods); break; }
                        _ = acro_node::shutdown_signal() => break,
                    }
                }
                Ok(())
            })
        }
    }
    registry::dispatch(&type_name, Hz { node, args: &args })?.await
}

fn print_stats(periods: &VecDeque<f64>) {
    match rate_stats(periods) {
        Some(s) => println!("average rate: {:.3}\n\tmin: {:.3}s max: {:.3}s std dev: {:.5}s window: {}", s.average_rate, s.min_period, s.max_period, s.std_dev, s.window),
        None => println!("no new messages"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_of_a_steady_stream() {
        let periods: VecDeque<f64> = [0.005, 0.005, 0.004, 0.006].into_iter().collect();
        let s = rate_stats(&periods).unwrap();
        assert!((s.average_rate - 200.0).abs() < 1e-9);
        assert_eq!((s.min_period, s.max_period, s.window), (0.004, 0.006, 5));
        assert!((s.std_dev - (0.5e-6f64).sqrt()).abs() < 1e-12);
    }
}
