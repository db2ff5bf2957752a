//! acro-train end to end on a tiny config: a run writes its checkpoint,
//! log, curves and an ONNX the policy node's metadata check accepts; a
//! SIGINT mid-run leaves a checkpoint that --resume continues from.

use std::process::Command;
use std::time::{Duration, Instant};

fn repo() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn train(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_acro-train")).args(args).env("ACRO_LOG", "warn").output().expect("acro-train")
}

fn state_iteration(run: &std::path::Path) -> u64 {
    let state: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(run.join("state.json")).unwrap()).unwrap();
    state["iteration"].as_u64().unwrap()
}

#[test]
fn a_run_checkpoints_logs_exports_and_resumes_after_an_interrupt() {
    let run = std::env::temp_dir().join(format!("acro_train_run_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&run);
    let config = repo().join("trainer/configs/smoke.toml");
    let out = train(&["train", "--config", config.to_str().unwrap(), "--run", run.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    for file in ["weights.ot", "state.json", "log.csv", "policy.onnx", "config.toml"] {
        assert!(run.join(file).exists(), "{file}");
    }
    assert_eq!(state_iteration(&run), 4);
    // Every agent's category is saved beside its level (a resume with other weights maps them by category).
    let state: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(run.join("state.json")).unwrap()).unwrap();
    let (levels, categories) = (state["levels"].as_array().unwrap(), state["categories"].as_array().unwrap());
    assert!(!levels.is_empty() && categories.len() == levels.len(), "{state}");
    assert!(categories.iter().all(|c| acro_terrain::lanes::Category::parse(c.as_str().unwrap()).is_some()), "{state}");
    let log = std::fs::read_to_string(run.join("log.csv")).unwrap();
    assert_eq!(log.lines().count(), 1 + 4, "{log}");
    assert!(log.lines().next().unwrap().contains("level_flat"), "{log}");
    // The exported model is one the policy node's metadata check accepts.
    let info = acro_model::writer::read_metadata(&std::fs::read(run.join("policy.onnx")).unwrap()).unwrap();
    acro_model::ModelInfo::from_props(&info).unwrap().check_against(&acro_model::ModelInfo::standard()).unwrap();

    // Where an iteration's time goes, on a scratch copy: the run is not touched.
    let log_before = std::fs::read_to_string(run.join("log.csv")).unwrap();
    let out = train(&["profile", "--run", run.to_str().unwrap(), "--iterations", "2", "--warmup", "1"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = String::from_utf8_lossy(&out.stdout);
    for part in ["whole iteration:", "collection: batched inference", "physics substeps", "observation (", "update (", "backward", "threads idle"] {
        assert!(table.contains(part), "{part} in\n{table}");
    }
    // libgomp reads its wait policy before main: the trainer runs itself again with it set.
    if std::env::var_os("OMP_WAIT_POLICY").is_none() {
        assert!(table.contains("OMP_WAIT_POLICY=PASSIVE"), "{table}");
    }
    let share = |part: &str| -> f64 {
        table.lines().find(|l| l.contains(part)).and_then(|l| l.split_whitespace().find(|w| w.ends_with('%') && w.len() > 1)).and_then(|w| w.trim_end_matches('%').parse().ok()).unwrap()
    };
    assert!(share("collection: env step") + share("update (") > 50.0, "{table}");
    assert_eq!(state_iteration(&run), 4, "the run itself stays at its checkpoint");
    assert_eq!(std::fs::read_to_string(run.join("log.csv")).unwrap(), log_before);

    // The evaluations of a run: skills (category x level) and speed tracking.
    let out = train(&["skills", "--run", run.to_str().unwrap(), "--episodes", "1", "--level-step", "10"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let skills = std::fs::read_to_string(run.join("skills.csv")).unwrap();
    assert_eq!(skills.lines().count(), 1 + 8 * 2, "8 categories x levels 0 and 10:\n{skills}");
    assert!(String::from_utf8_lossy(&out.stdout).contains("weave_poles"));
    assert!(String::from_utf8_lossy(&out.stdout).contains("falls %"));
    assert!(skills.starts_with("category,level,difficulty,success_rate,fall_rate,episodes\n"), "{skills}");
    for row in skills.lines().skip(1) {
        let fields: Vec<&str> = row.split(',').collect();
        let (success, falls): (f64, f64) = (fields[3].parse().unwrap(), fields[4].parse().unwrap());
        // An episode that fell did not succeed.
        assert!((0.0..=1.0).contains(&falls) && success + falls <= 1.0 + 1e-9, "{row}");
    }
    // Two runs' skills side by side (the second here: this run's skills.csv with its successes halved).
    let other = run.with_file_name(format!("{}_other", run.file_name().unwrap().to_string_lossy()));
    let _ = std::fs::remove_dir_all(&other);
    std::fs::create_dir_all(&other).unwrap();
    let halved: String = skills
        .lines()
        .enumerate()
        .map(|(i, row)| {
            if i == 0 {
                return format!("{row}\n");
            }
            let mut f: Vec<String> = row.split(',').map(String::from).collect();
            f[3] = format!("{:.3}", f[3].parse::<f64>().unwrap() / 2.0);
            format!("{}\n", f.join(","))
        })
        .collect();
    std::fs::write(other.join("skills.csv"), &halved).unwrap();
    let compared = run.with_file_name(format!("{}_compared", run.file_name().unwrap().to_string_lossy()));
    let out = train(&["compare-skills", "--run", run.to_str().unwrap(), "--run", other.to_str().unwrap(), "-o", compared.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let long = std::fs::read_to_string(compared.join("skills_comparison.csv")).unwrap();
    assert_eq!(long.lines().count(), 1 + 2 * 8 * 2, "{long}");
    let flat_rate = |label: &str| -> f64 {
        let row = long.lines().find(|l| l.starts_with(&format!("\"{label}\",flat,0,"))).unwrap_or_else(|| panic!("{label} flat 0 in\n{long}"));
        row.split(',').nth(4).unwrap().parse().unwrap()
    };
    let (name, other_name) = (run.file_name().unwrap().to_string_lossy().into_owned(), other.file_name().unwrap().to_string_lossy().into_owned());
    assert!((flat_rate(&other_name) - flat_rate(&name) / 2.0).abs() < 2e-3, "{long}");
    let shown = String::from_utf8_lossy(&out.stdout);
    assert!(shown.contains(&name) && shown.contains(&other_name) && shown.contains("weave_poles"), "{shown}");
    let png = std::fs::read(compared.join("skills_comparison.png")).unwrap();
    assert!(png.starts_with(b"\x89PNG"));
    // A run that skills has not evaluated is refused by name.
    std::fs::remove_file(other.join("skills.csv")).unwrap();
    let out = train(&["compare-skills", "--run", run.to_str().unwrap(), "--run", other.to_str().unwrap(), "-o", compared.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("has no skills.csv") && err.contains(&other_name), "{err}");
    let _ = (std::fs::remove_dir_all(&other), std::fs::remove_dir_all(&compared));

    let out = train(&["speeds", "--run", run.to_str().unwrap(), "--commands", "0.4", "0.8", "--episodes", "2"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let speeds = std::fs::read_to_string(run.join("speeds.csv")).unwrap();
    let rows: Vec<Vec<f64>> = speeds.lines().skip(1).map(|l| l.split(',').map(|v| v.parse().unwrap()).collect()).collect();
    assert_eq!(rows.len(), 2, "{speeds}");
    assert_eq!((rows[0][0], rows[1][0], rows[0][4]), (0.4, 0.8, 2.0), "{speeds}");
    assert!(rows.iter().all(|r| r[3] <= 2.0 && r[1].is_finite()), "{speeds}");
    // With the training's exploration noise: its own files, the mean-action ones kept.
    let out = train(&["speeds", "--run", run.to_str().unwrap(), "--commands", "0.6", "--episodes", "2", "--sampled"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let sampled = std::fs::read_to_string(run.join("speeds_sampled.csv")).unwrap();
    assert_eq!(sampled.lines().count(), 2, "{sampled}");
    assert!(sampled.lines().nth(1).unwrap().starts_with("0.60,"), "{sampled}");
    // ... drawn from the run's seed: the same table again.
    let out = train(&["speeds", "--run", run.to_str().unwrap(), "--commands", "0.6", "--episodes", "2", "--sampled"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(std::fs::read_to_string(run.join("speeds_sampled.csv")).unwrap(), sampled);
    assert_eq!(std::fs::read_to_string(run.join("speeds.csv")).unwrap(), speeds);

    // Longer, interrupted: SIGINT finishes the iteration and checkpoints.
    // Episodes of 0.5 s, so that some end and fill the log's episode window.
    let raised = std::fs::read_to_string(run.join("config.toml")).unwrap().replace("iterations = 4", "iterations = 400").replace("[env]\n", "[env]\nepisode_length = 0.5\n");
    std::fs::write(run.join("config.toml"), raised).unwrap();
    let mut child = Command::new(env!("CARGO_BIN_EXE_acro-train")).args(["train", "--run", run.to_str().unwrap(), "--resume"]).env("ACRO_LOG", "warn").spawn().unwrap();
    let started = Instant::now();
    while state_iteration(&run) < 8 && started.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(100));
    }
    unsafe { kill(child.id() as i32, 2) };
    let status = child.wait().unwrap();
    assert!(status.success(), "SIGINT is a clean stop: {status:?}");
    let stopped_at = state_iteration(&run);
    assert!((8..400).contains(&stopped_at), "{stopped_at}");
    let rows = std::fs::read_to_string(run.join("log.csv")).unwrap().lines().count() as u64 - 1;
    assert_eq!(rows, stopped_at, "one log row per iteration, none lost or repeated");
    // And it continues from there, with the log's episode window.
    let window = |run: &std::path::Path| -> Vec<serde_json::Value> {
        let state: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(run.join("state.json")).unwrap()).unwrap();
        state["recent_episodes"].as_array().cloned().unwrap_or_default()
    };
    let before = window(&run);
    assert!(!before.is_empty() && before.len() <= 200, "{} episodes in the window", before.len());
    let out = train(&["train", "--run", run.to_str().unwrap(), "--resume", "--max-iterations", "2"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(state_iteration(&run), stopped_at + 2);
    let after = window(&run);
    // Far from the 200 the window holds: nothing was evicted.
    assert!(after.len() < 200 && after.starts_with(&before), "the resumed window starts with the saved one ({} saved, {} after)", before.len(), after.len());
    let _ = std::fs::remove_dir_all(&run);
}

#[test]
fn a_run_can_start_from_an_exported_actor_and_warm_up_its_critic_first() {
    let run = std::env::temp_dir().join(format!("acro_train_warm_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&run);
    std::fs::create_dir_all(&run).unwrap();
    let start = acro_model::ActorWeights::random(11);
    let start_file = run.join("start.onnx");
    acro_model::writer::save(&start, &acro_model::ModelInfo::standard(), &start_file).unwrap();
    let smoke = std::fs::read_to_string(repo().join("trainer/configs/smoke.toml")).unwrap();
    let with = |warmup: usize| smoke.replace("[run]", &format!("[run]\ninit_actor = {:?}\ncritic_warmup_iterations = {warmup}", start_file.to_str().unwrap()));
    let config = run.join("warm.toml");
    let exported = |config_text: String, name: &str| {
        std::fs::write(&config, config_text).unwrap();
        let out = train(&["train", "--config", config.to_str().unwrap(), "--run", run.join(name).to_str().unwrap()]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        acro_model::read_weights(&std::fs::read(run.join(name).join("policy.onnx")).unwrap()).unwrap()
    };
    // Four iterations, all of them critic warm-up: the actor is the one it started from.
    assert_eq!(exported(with(4), "frozen"), start);
    // A directory with only the config and the exported actor (as shipped in
    // policy_models/) is evaluated from the actor.
    std::fs::remove_file(run.join("frozen/weights.ot")).unwrap();
    let out = train(&["speeds", "--run", run.join("frozen").to_str().unwrap(), "--commands", "0.6", "--episodes", "1"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    // ... but sampling needs the learned std, which only the checkpoint has.
    let out = train(&["speeds", "--run", run.join("frozen").to_str().unwrap(), "--commands", "0.6", "--episodes", "1", "--sampled"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("weights.ot"), "{}", String::from_utf8_lossy(&out.stderr));
    // One warm-up iteration, then PPO moves the actor.
    assert_ne!(exported(with(1), "moved"), start);
    // A missing start file is refused by name.
    std::fs::write(&config, smoke.replace("[run]", "[run]\ninit_actor = \"no/such.onnx\"")).unwrap();
    let out = train(&["train", "--config", config.to_str().unwrap(), "--run", run.join("missing").to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such.onnx"), "{}", String::from_utf8_lossy(&out.stderr));
    let _ = std::fs::remove_dir_all(&run);
}

#[test]
fn a_resumed_run_can_be_forked_onto_an_exported_actor() {
    let dir = std::env::temp_dir().join(format!("acro_train_fork_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let run = dir.join("run");
    let config = repo().join("trainer/configs/smoke.toml");
    let out = train(&["train", "--config", config.to_str().unwrap(), "--run", run.to_str().unwrap(), "--max-iterations", "2"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let picked = acro_model::ActorWeights::random(23);
    let picked_file = dir.join("picked.onnx");
    acro_model::writer::save(&picked, &acro_model::ModelInfo::standard(), &picked_file).unwrap();
    let run_arg = run.to_str().unwrap();
    // Without --resume there is no checkpoint to fork: refused.
    let out = train(&["train", "--config", config.to_str().unwrap(), "--run", dir.join("other").to_str().unwrap(), "--actor", picked_file.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("--resume"), "{}", String::from_utf8_lossy(&out.stderr));
    // Forked and checkpointed at once: the run's actor is the picked one, its counters the checkpoint's.
    let out = train(&["train", "--run", run_arg, "--resume", "--actor", picked_file.to_str().unwrap(), "--max-iterations", "0"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(state_iteration(&run), 2);
    assert_eq!(acro_model::read_weights(&std::fs::read(run.join("policy.onnx")).unwrap()).unwrap(), picked);
    // ... and it trains on from there.
    let out = train(&["train", "--run", run_arg, "--resume", "--max-iterations", "1"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(state_iteration(&run), 3);
    assert_ne!(acro_model::read_weights(&std::fs::read(run.join("policy.onnx")).unwrap()).unwrap(), picked);
    // A missing file is refused by name.
    let out = train(&["train", "--run", run_arg, "--resume", "--actor", "no/such.onnx", "--max-iterations", "0"]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such.onnx"), "{}", String::from_utf8_lossy(&out.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

unsafe extern "C" {
    fn kill(pid: i32, signal: i32) -> i32;
}

#[test]
fn an_ablation_config_extends_its_base_and_its_model_carries_the_mask() {
    let dir = std::env::temp_dir().join(format!("acro_train_ablation_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("mask_joint_pos.toml");
    let smoke = repo().join("trainer/configs/smoke.toml");
    std::fs::write(&config, format!("extends = {:?}\n[env]\nmask = [\"joint_pos\"]\n[run]\niterations = 2\n", smoke.to_str().unwrap())).unwrap();
    let shown = train(&["config", config.to_str().unwrap()]);
    assert!(shown.status.success(), "{}", String::from_utf8_lossy(&shown.stderr));
    let shown = String::from_utf8_lossy(&shown.stdout).to_string();
    assert!(shown.contains("agents = 8") && shown.contains("joint_pos") && shown.contains("iterations = 2") && !shown.contains("extends"), "{shown}");

    let run = dir.join("run");
    let out = train(&["train", "--config", config.to_str().unwrap(), "--run", run.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(state_iteration(&run), 2);
    // The run keeps the merged config, so --resume needs nothing outside it.
    let saved = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(!saved.lines().any(|l| l.starts_with("extends")) && saved.contains("agents = 8"), "{saved}");

    // Whoever runs the exported actor builds its input with the mask.
    let props = acro_model::writer::read_metadata(&std::fs::read(run.join("policy.onnx")).unwrap()).unwrap();
    let info = acro_model::ModelInfo::from_props(&props).unwrap();
    info.check_against(&acro_model::ModelInfo::standard()).unwrap();
    assert_eq!(info.layout.masked, ["joint_pos"]);
    let mut builder = acro_obs::ObservationBuilder::new(info.layout.clone());
    let mut robot = acro_obs::RobotInput { base_orientation: [0.0, 0.0, 0.0, 1.0], joint_positions: acro_robot::DEFAULT_JOINT_POSITIONS, ..Default::default() };
    robot.joint_positions[0] += 0.3;
    let obs = builder.build(&robot, &acro_obs::GoalTracker::default(), &acro_terrain::Terrain::flat());
    let j = info.layout.block("joint_pos").unwrap();
    assert!(obs[j.offset..j.offset + j.size].iter().all(|v| *v == 0.0));
    let full = acro_obs::ObservationBuilder::new(acro_obs::Layout::standard()).build(&robot, &acro_obs::GoalTracker::default(), &acro_terrain::Terrain::flat());
    assert!((full[j.offset] - 0.3).abs() < 1e-6, "without the mask the offset shows");

    // A typo in the file it extends is refused naming that file.
    std::fs::write(dir.join("base.toml"), "[env]\nagnets = 8\n").unwrap();
    std::fs::write(&config, "extends = \"base.toml\"\n").unwrap();
    let out = train(&["config", config.to_str().unwrap()]);
    let err = String::from_utf8_lossy(&out.stderr).to_string();
    assert!(!out.status.success() && err.contains("base.toml") && err.contains("agnets"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
