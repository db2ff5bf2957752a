//! `acro model`: write, inspect and run policy models without ROS.

use anyhow::Result;
use clap::Subcommand;

#[derive(Debug, Clone, Subcommand)]
pub enum ModelCommand {
    /// The network with a zero last layer: actions 0, the robot holds its default pose.
    StandStill {
        #[arg(short, long)]
        output: std::path::PathBuf,
        #[arg(long, default_value_t = 1)]
        seed: u64,
    },
    /// The network with random weights (for tests and benchmarks).
    Random {
        #[arg(short, long)]
        output: std::path::PathBuf,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Multiply the last layer by this: above ~20 the actions saturate the clip, as a trained actor's can.
        #[arg(long, default_value_t = 1.0)]
        gain: f32,
        /// Observation blocks the model takes as zeros (an input ablation's layout).
        #[arg(long, num_args = 1..)]
        mask: Vec<String>,
    },
    /// A model's metadata, its contract, and whether this build's policy node accepts it.
    Info {
        model: std::path::PathBuf,
        /// A lock-step bag (acro bag record of a lock-step run): also report the
        /// share of the model's raw actions beyond its clip on its sensor sets.
        #[arg(long)]
        bag: Option<std::path::PathBuf>,
        /// The commanded speed until the bag's /cmd_vel says otherwise [m/s].
        #[arg(long, default_value_t = 0.6)]
        speed: f64,
    },
    /// The element-wise mean of several models' weights (checkpoint averaging):
    /// models of one contract, e.g. snapshots of one training run.
    Average {
        /// Two or more models (ONNX) with the same metadata.
        #[arg(required = true, num_args = 2..)]
        models: Vec<std::path::PathBuf>,
        #[arg(short, long)]
        output: std::path::PathBuf,
    },
    /// Run a model on observations (one per line, comma-separated) and print the actions.
    Run {
        model: std::path::PathBuf,
        /// File of observations; `-` for standard input.
        #[arg(long, default_value = "-")]
        input: String,
        /// Which engine computes the network: auto, portable or onnxruntime.
        #[arg(long, default_value = "auto")]
        inference: acro_policy::Inference,
    },
}

pub fn model_command(command: &ModelCommand) -> Result<()> {
    use acro_model::{ActorWeights, ModelInfo};
    match command {
        ModelCommand::StandStill { output, seed } => {
            let weights = ActorWeights::stand_still(*seed);
            acro_model::writer::save(&weights, &ModelInfo::standard(), output)?;
            println!("wrote {} ({} parameters)", output.display(), weights.parameter_count());
            Ok(())
        }
        ModelCommand::Random { output, seed, gain, mask } => {
            let mut weights = ActorWeights::random(*seed);
            for t in weights.tensors.iter_mut().filter(|t| t.name.starts_with("mlp.3.")) {
                t.data.iter_mut().for_each(|v| *v *= gain);
            }
            let mut info = ModelInfo::standard();
            info.layout = info.layout.with_masked(mask).map_err(|e| anyhow::anyhow!("--mask: {e}"))?;
            acro_model::writer::save(&weights, &info, output)?;
            println!("wrote {} ({} parameters)", output.display(), weights.parameter_count());
            Ok(())
        }
        ModelCommand::Info { model, bag, speed } => {
            let bytes = std::fs::read(model).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", model.display()))?;
            for (key, value) in acro_model::writer::read_metadata(&bytes)? {
                println!("{key}: {value}");
            }
            // The contract in words, from the file's own metadata.
            if let Ok(info) = ModelInfo::from_props(&acro_model::writer::read_metadata(&bytes)?) {
                println!("--- contract ---\n{}", info.describe().trim_end());
            }
            match acro_policy::PolicyRuntime::load(model, &ModelInfo::standard()) {
                Ok(runtime) if !runtime.info.layout.masked.is_empty() => {
                    println!("accepted by this policy node, which feeds it {:?} as zeros (an input ablation); engine: {}", runtime.info.layout.masked, engine_words(runtime.engine()))
                }
                Ok(runtime) => println!("accepted by this policy node; engine: {}", engine_words(runtime.engine())),
                Err(e) => println!("refused: {e}"),
            }
            if let Some(bag) = bag {
                println!("{}", crate::saturation::from_bag(model, bag, *speed)?.describe());
            }
            Ok(())
        }
        ModelCommand::Average { models, output } => {
            let read = |path: &std::path::PathBuf| -> Result<(ActorWeights, ModelInfo)> {
                let bytes = std::fs::read(path).map_err(|e| anyhow::anyhow!("cannot read {}: {e}", path.display()))?;
                let weights = acro_model::read_weights(&bytes).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
                let info = ModelInfo::from_props(&acro_model::writer::read_metadata(&bytes)?).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
                Ok((weights, info))
            };
            let inputs = models.iter().map(read).collect::<Result<Vec<_>>>()?;
            let (mean, info) = acro_model::average(&inputs).map_err(|e| anyhow::anyhow!("{e} (models: {})", models.iter().map(|m| m.display().to_string()).collect::<Vec<_>>().join(", ")))?;
            acro_model::writer::save(&mean, &info, output)?;
            println!("wrote {}: the mean of {} models ({} parameters each)", output.display(), models.len(), mean.parameter_count());
            Ok(())
        }
        ModelCommand::Run { model, input, inference } => {
            use std::io::BufRead;
            let mut runtime = acro_policy::PolicyRuntime::load_with(model, &ModelInfo::standard(), *inference)?;
            let reader: Box<dyn BufRead> =
                if input == "-" { Box::new(std::io::stdin().lock()) } else { Box::new(std::io::BufReader::new(std::fs::File::open(input).map_err(|e| anyhow::anyhow!("cannot read {input}: {e}"))?)) };
            for (n, line) in reader.lines().enumerate() {
                let line = line?;
                if line.trim().is_empty() {
                    continue;
                }
                let obs: Vec<f32> = line.split(',').map(|v| v.trim().parse::<f32>()).collect::<Result<_, _>>().map_err(|e| anyhow::anyhow!("line {}: {e}", n + 1))?;
                let actions = runtime.infer(&obs)?;
                println!("{}", actions.iter().map(|a| format!("{a:.9e}")).collect::<Vec<_>>().join(","));
            }
            Ok(())
        }
    }
}

/// What `acro model info` says of the engine `auto` picked.
fn engine_words(engine: acro_policy::Inference) -> &'static str {
    match engine {
        acro_policy::Inference::Portable => "portable (the Acrobotics actor's graph: the same actions on every CPU)",
        _ => "onnxruntime (not the Acrobotics actor's graph: ONNX Runtime's kernels differ in the last bits between CPUs)",
    }
}
