//! The exported actor checked independently (onnx checker, Python
//! onnxruntime, a numpy forward from the same weights) against our `ort`
//! runtime; and models that do not fit refused with the difference named.

mod support;

use acro_model::{ActorWeights, ModelInfo};
use acro_policy::PolicyRuntime;
use std::process::Command;
use std::time::Duration;
use support::*;

fn observations(count: usize, seed: u64) -> Vec<Vec<f32>> {
    // A small LCG: the test's own values, nothing to do with the model's seed.
    let mut state = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
    (0..count)
        .map(|_| {
            (0..acro_obs::OBS_SIZE)
                .map(|_| {
                    state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    ((state >> 33) as f64 / (1u64 << 31) as f64 * 4.0 - 2.0) as f32
                })
                .collect()
        })
        .collect()
}

#[test]
fn writer_output_passes_onnx_checker_and_three_runtimes_agree() {
    let dir = scratch_dir("policy_model");
    let model = dir.join("random.onnx");
    let mut write = Command::new(acro());
    write.args(["model", "random", "--seed", "5", "-o", model.to_str().unwrap()]);
    run_ok("acro model random", write, Duration::from_secs(30));
    let obs = observations(6, 11);
    let csv: String = obs.iter().map(|o| o.iter().map(|v| format!("{v:.9e}")).collect::<Vec<_>>().join(",") + "\n").collect();
    let obs_file = dir.join("obs.csv");
    std::fs::write(&obs_file, &csv).unwrap();

    let mut check = Command::new(python());
    check.arg(peer_script("onnx_check.py")).arg(&model).arg(&obs_file);
    let out = run_ok("onnx_check.py", check, Duration::from_secs(120));
    let result: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(result["checker"], "ok");
    assert_eq!(result["inputs"][0][0], "obs");
    assert_eq!(result["inputs"][0][1][1], 1615);
    assert_eq!(result["outputs"][0][0], "actions");
    assert_eq!(result["outputs"][0][1][1], 12);
    assert_eq!(result["metadata_keys"].as_array().unwrap().len(), acro_model::metadata::keys::ALL.len());

    let mut run = Command::new(acro());
    run.args(["model", "run", model.to_str().unwrap(), "--input", obs_file.to_str().unwrap()]);
    let ours: Vec<Vec<f64>> = run_ok("acro model run", run, Duration::from_secs(60)).lines().map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(ours.len(), obs.len());
    let python_ort = &result["onnxruntime"];
    let numpy = &result["numpy"];
    let mut worst: f64 = 0.0;
    for (i, row) in ours.iter().enumerate() {
        for (j, ours) in row.iter().enumerate() {
            let a = python_ort[i][j].as_f64().unwrap();
            let b = numpy[i][j].as_f64().unwrap();
            worst = worst.max((ours - a).abs()).max((ours - b).abs()).max((a - b).abs());
        }
    }
    assert!(worst < 1e-5, "runtimes disagree by {worst}");
    // Random weights give non-trivial actions (the comparison means something).
    assert!(ours.iter().flatten().any(|a| a.abs() > 0.05), "{ours:?}");
}

#[test]
fn acro_model_average_writes_the_element_wise_mean_and_refuses_another_contract() {
    let dir = scratch_dir("model_average");
    let path = |name: &str| dir.join(name).to_str().unwrap().to_string();
    for (name, seed, mask) in [("a.onnx", "5", None), ("b.onnx", "6", None), ("masked.onnx", "7", Some("history"))] {
        let mut write = Command::new(acro());
        write.args(["model", "random", "--seed", seed, "-o", &path(name)]);
        if let Some(mask) = mask {
            write.args(["--mask", mask]);
        }
        run_ok("acro model random", write, Duration::from_secs(30));
    }
    let mut average = Command::new(acro());
    average.args(["model", "average", &path("a.onnx"), &path("b.onnx"), "-o", &path("mean.onnx")]);
    run_ok("acro model average", average, Duration::from_secs(30));
    // The onnx package reads all three files on its own: every initializer
    // of the mean is the mean of the two, the metadata is the inputs', and
    // the file passes the checker.
    let script = r#"
import sys, onnx, numpy as np
from onnx import numpy_helper
a, b, m = (onnx.load(p) for p in sys.argv[1:4])
onnx.checker.check_model(m)
arrays = lambda model: {t.name: numpy_helper.to_array(t) for t in model.graph.initializer}
a, b, m, props = arrays(a), arrays(b), arrays(m), [{p.key: p.value for p in x.metadata_props} for x in (a, m)]
assert props[0] == props[1], "metadata differs"
assert sorted(a) == sorted(m), "initializers differ"
floats = [k for k in a if a[k].dtype == np.float32]
worst = max(float(np.abs(m[k] - (a[k] + b[k]) / 2).max()) for k in floats)
spread = max(float(np.abs(a[k] - b[k]).max()) for k in floats)
print(len(floats), worst, spread)
"#;
    let mut check = Command::new(python());
    check.args(["-c", script, &path("a.onnx"), &path("b.onnx"), &path("mean.onnx")]);
    let out = run_ok("numpy check of the mean", check, Duration::from_secs(60));
    let fields: Vec<f64> = out.split_whitespace().map(|v| v.parse().unwrap()).collect();
    assert_eq!(fields[0] as usize, ActorWeights::expected_shapes().len(), "{out}");
    assert!(fields[1] < 1e-6 && fields[2] > 0.1, "mean off by {} (the inputs differ by up to {})", fields[1], fields[2]);
    // The mean runs in the policy node's runtime.
    PolicyRuntime::load(&dir.join("mean.onnx"), &ModelInfo::standard()).unwrap();

    let refused = Command::new(acro()).args(["model", "average", &path("a.onnx"), &path("masked.onnx"), "-o", &path("bad.onnx")]).output().unwrap();
    let stderr = String::from_utf8_lossy(&refused.stderr);
    assert!(!refused.status.success() && stderr.contains("another contract") && stderr.contains("acrobotics.observation_layout"), "{stderr}");
    assert!(!dir.join("bad.onnx").exists());
}

#[test]
fn shipped_stand_still_model_outputs_zero_actions() {
    let path = repo_root().join("policy_models/stand_still.onnx");
    let mut runtime = PolicyRuntime::load(&path, &ModelInfo::standard()).unwrap();
    for obs in observations(3, 2) {
        assert_eq!(runtime.infer(&obs).unwrap(), [0.0; 12]);
    }
    assert_eq!(runtime.targets(&[0.0; 12]), acro_robot::DEFAULT_JOINT_POSITIONS);
}

fn write_model(name: &str, info: &ModelInfo) -> std::path::PathBuf {
    let path = scratch_dir(&format!("refused_{name}")).join("model.onnx");
    acro_model::writer::save(&ActorWeights::stand_still(1), info, &path).unwrap();
    path
}

#[test]
fn models_that_do_not_fit_are_refused_naming_the_difference() {
    let standard = ModelInfo::standard();
    let mut permuted = standard.clone();
    permuted.joint_names.swap(1, 2);
    let err = PolicyRuntime::load(&write_model("permuted", &permuted), &standard).err().unwrap().to_string();
    assert!(err.contains("joint 1 is LF_KFE (expected LF_HFE)"), "{err}");

    let mut resized = standard.clone();
    resized.layout.blocks[9].size = 1000;
    let err = PolicyRuntime::load(&write_model("resized", &resized), &standard).err().unwrap().to_string();
    assert!(err.contains("heights"), "{err}");

    let mut slower = standard.clone();
    slower.control_period = 0.04;
    let err = PolicyRuntime::load(&write_model("slower", &slower), &standard).err().unwrap().to_string();
    assert!(err.contains("control period 0.04"), "{err}");

    // Metadata key removed from a good file.
    let good = std::fs::read(write_model("good", &standard)).unwrap();
    use prost::Message;
    let mut model = acro_model::onnx::ModelProto::decode(&good[..]).unwrap();
    model.metadata_props.retain(|p| p.key.as_deref() != Some(acro_model::metadata::keys::JOINT_NAMES));
    let stripped = scratch_dir("refused_missing").join("model.onnx");
    std::fs::write(&stripped, model.encode_to_vec()).unwrap();
    let err = PolicyRuntime::load(&stripped, &standard).err().unwrap().to_string();
    assert!(err.contains("acrobotics.joint_names"), "{err}");

    let err = PolicyRuntime::load(&repo_root().join("README.md"), &standard).err().unwrap().to_string();
    assert!(err.contains("not an ONNX model"), "{err}");
}

#[test]
fn a_masked_model_is_accepted_and_acro_model_info_names_its_zeroed_inputs() {
    let mut masked = ModelInfo::standard();
    masked.layout = masked.layout.with_masked(&["base_lin_vel".into(), "history".into()]).unwrap();
    let path = write_model("masked_ok", &masked);
    let runtime = PolicyRuntime::load(&path, &ModelInfo::standard()).unwrap();
    assert_eq!(runtime.info.layout.masked, ["base_lin_vel", "history"]);
    let out = std::process::Command::new(acro()).args(["model", "info", path.to_str().unwrap()]).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && stdout.contains("as zeros") && stdout.contains("\"base_lin_vel\", \"history\""), "{stdout}");
}

/// Graphs made by the onnx package (tests/peers/bad_models.py) with the
/// stand-still model's metadata: valid metadata, wrong graph.
fn bad_graphs() -> std::path::PathBuf {
    let dir = scratch_dir("bad_graphs");
    let status = Command::new(python()).arg(peer_script("bad_models.py")).arg(repo_root().join("policy_models/stand_still.onnx")).arg(&dir).status().unwrap();
    assert!(status.success());
    dir
}

#[test]
fn graphs_that_do_not_fit_their_metadata_are_refused_at_load() {
    let dir = bad_graphs();
    let standard = ModelInfo::standard();
    for (file, expected) in [("wrong_input.onnx", "input obs has shape [-1, 48]"), ("wrong_output.onnx", "output actions has shape [-1, 8]"), ("nan_output.onnx", "non-finite actions")] {
        let path = dir.join(file);
        let err = PolicyRuntime::load(&path, &standard).err().unwrap_or_else(|| panic!("{file} was accepted")).to_string();
        assert!(err.contains(expected), "{file}: {err}");
        // acro model info says so too, instead of "accepted".
        let out = Command::new(acro()).args(["model", "info"]).arg(&path).output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(stdout.contains("refused:") && stdout.contains(expected), "{file}: {stdout}");
    }
    // Finite on a zero observation (so it loads), NaN on any real one: the
    // action path returns an error, never NaN actions or targets.
    let mut runtime = PolicyRuntime::load(&dir.join("nan_on_input.onnx"), &standard).unwrap();
    let size = runtime.info.layout.size;
    let err = runtime.act(&vec![0.5; size]).unwrap_err();
    assert!(matches!(err, acro_policy::RuntimeError::NonFinite { count: 12, .. }), "{err}");
}

/// policy_models/FORMAT.md's worked example of the action path; and a
/// format-1 file (the shipped actor) loads with today's values.
#[test]
fn the_format_documents_action_example_holds_and_format_1_files_load() {
    let runtime = PolicyRuntime::load(&repo_root().join("policy_models/stand_still.onnx"), &ModelInfo::standard()).unwrap();
    let clip = runtime.info.action_clip;
    let raw: [f64; 12] = std::array::from_fn(|i| match i {
        0 => 3.0,  // LF_HAA
        2 => 2.8,  // LF_KFE
        3 => -0.3, // RF_HAA
        _ => 0.0,
    });
    let targets = runtime.targets(&raw.map(|a| a.clamp(-clip, clip)));
    assert!((targets[2] - -0.2).abs() < 1e-12 && (targets[0] - 0.49).abs() < 1e-12 && (targets[3] - -0.15).abs() < 1e-12, "{targets:?}");
    // stand_still.onnx stays at format 1: the compatibility fixture. The shipped actor is format 2.
    let old = PolicyRuntime::load(&repo_root().join("policy_models/stand_still.onnx"), &ModelInfo::standard()).unwrap();
    assert_eq!((old.info.format_version, old.info.upgraded_from(), old.info.action_clip), (1, Some(1), 1.2));
    let shipped = PolicyRuntime::load(&repo_root().join("policy_models/cpu_small/policy.onnx"), &ModelInfo::standard()).unwrap();
    assert_eq!((shipped.info.format_version, shipped.info.upgraded_from()), (2, None));
    let out = Command::new(acro()).args(["model", "info"]).arg(repo_root().join("policy_models/stand_still.onnx")).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("format 1 (older") && stdout.contains("accepted by this policy node") && stdout.contains("clip(action_i, ±1.2)"), "{stdout}");
    assert!(String::from_utf8_lossy(&out.stderr).contains("format-1 model"), "the log says so");
}

/// `acro model info --bag`: the share of raw actions beyond the clip on a
/// lock-step bag's sensor sets, through the policy node's own step.
#[test]
fn model_info_reports_how_often_the_actions_saturate_the_clip() {
    let bag = repo_root().join("bags/barkour_lockstep.mcap");
    let share = |model: &str| -> (f64, usize) {
        let out = Command::new(acro()).args(["model", "info", model, "--bag"]).arg(&bag).current_dir(repo_root()).output().unwrap();
        let stdout = String::from_utf8_lossy(&out.stdout).to_string();
        let line = stdout.lines().find(|l| l.starts_with("raw actions beyond the clip")).unwrap_or_else(|| panic!("{stdout}\n{}", String::from_utf8_lossy(&out.stderr)));
        let percent: f64 = line.split(": ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
        let steps: usize = line.split(" over ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
        (percent, steps)
    };
    let (none, steps) = share("policy_models/stand_still.onnx");
    assert_eq!(none, 0.0);
    assert!(steps >= 700, "{steps} of the bag's 751 sensor sets");
    // The shipped actor saturates (issue 18's diagnosis): most raw values lie past ±1.2.
    let (shipped, _) = share("policy_models/cpu_small/policy.onnx");
    assert!(shipped > 50.0, "{shipped} %");
}

/// The portable engine (the default for the Acrobotics actor's own graph)
/// against ONNX Runtime on the same file: the same actions to float32
/// rounding, on the shipped model and on random weights; any other graph
/// goes to ONNX Runtime under `auto` and is refused under `portable`.
#[test]
fn the_portable_engine_agrees_with_onnx_runtime_and_takes_only_the_actors_graph() {
    use acro_policy::Inference;
    let standard = ModelInfo::standard();
    let random = scratch_dir("portable_engine").join("random.onnx");
    acro_model::writer::save(&ActorWeights::random(9), &standard, &random).unwrap();
    for path in [repo_root().join("policy_models/paper_cpu_avg_7400_8000/policy.onnx"), random] {
        let mut portable = PolicyRuntime::load(&path, &standard).unwrap();
        assert_eq!(portable.engine(), Inference::Portable, "{}", path.display());
        let mut ort = PolicyRuntime::load_with(&path, &standard, Inference::Onnxruntime).unwrap();
        assert_eq!(ort.engine(), Inference::Onnxruntime);
        let mut worst: f64 = 0.0;
        let mut largest: f64 = 0.0;
        for obs in observations(40, 3) {
            let (a, b) = (portable.infer(&obs).unwrap(), ort.infer(&obs).unwrap());
            assert_eq!(a, portable.infer(&obs).unwrap(), "the portable engine is not repeatable");
            for j in 0..12 {
                worst = worst.max((a[j] - b[j]).abs() / b[j].abs().max(1.0));
                largest = largest.max(b[j].abs());
            }
        }
        assert!(worst < 1e-5, "{}: portable and ONNX Runtime differ by {worst}", path.display());
        assert!(largest > 0.05, "the comparison means nothing on near-zero actions");
    }
    // A graph other than the actor's: ONNX Runtime under auto, refused with the reason under portable.
    let other = bad_graphs().join("nan_on_input.onnx");
    assert_eq!(PolicyRuntime::load(&other, &standard).unwrap().engine(), Inference::Onnxruntime);
    let err = PolicyRuntime::load_with(&other, &standard, Inference::Portable).err().expect("portable took another graph").to_string();
    assert!(err.contains("the portable engine runs only the Acrobotics actor's graph") && err.contains("onnxruntime"), "{err}");
}
