//! The exported actor computes what tch computes: the same observations
//! through tch's forward and through the ONNX file in Python onnxruntime
//! (and the numpy reference of tests/peers) agree within 1e-5.

use acro_train::net::ActorCritic;
use std::process::Command;
use tch::{Device, Kind, Tensor, nn};

fn repo() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

#[test]
fn exported_actor_matches_the_tch_forward_within_1e_5() {
    tch::manual_seed(7);
    let layout = acro_obs::Layout::standard();
    let vs = nn::VarStore::new(Device::Cpu);
    let ac = ActorCritic::new(&vs, &layout, 1.0, Some(1.0));
    // The small initial last layer would hide differences: make it ordinary.
    tch::no_grad(|| {
        for (name, mut var) in vs.variables() {
            if name.starts_with("actor.mlp.3") {
                var.copy_(&(Tensor::randn(var.size(), (Kind::Float, Device::Cpu)) * 0.2));
            }
        }
    });
    let obs = Tensor::randn([16, layout.size as i64], (Kind::Float, Device::Cpu)).clamp(-3.0, 3.0);
    let expected = tch::no_grad(|| ac.actor.forward(&obs));
    let dir = std::env::temp_dir().join(format!("acro_train_export_{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let model = dir.join("actor.onnx");
    std::fs::write(&model, acro_train::export_bytes(&vs, &[]).unwrap()).unwrap();
    let rows: Vec<Vec<f32>> = (0..16).map(|i| Vec::<f32>::try_from(&obs.get(i)).unwrap()).collect();
    let csv: String = rows.iter().map(|r| r.iter().map(|v| format!("{v:e}")).collect::<Vec<_>>().join(",") + "\n").collect();
    let obs_file = dir.join("obs.csv");
    std::fs::write(&obs_file, csv).unwrap();
    let out = Command::new(repo().join(".venv/bin/python")).arg(repo().join("tests/peers/onnx_check.py")).arg(&model).arg(&obs_file).output().expect("python peer");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let json: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let mut worst: f64 = 0.0;
    for runtime in ["onnxruntime", "numpy"] {
        for (i, row) in json[runtime].as_array().unwrap().iter().enumerate() {
            for (j, v) in row.as_array().unwrap().iter().enumerate() {
                let want = expected.double_value(&[i as i64, j as i64]);
                worst = worst.max((v.as_f64().unwrap() - want).abs());
            }
        }
    }
    println!("worst difference tch vs onnxruntime / numpy: {worst:.2e}");
    assert!(worst < 1e-5, "worst difference {worst}");
    let spread = expected.std(true).double_value(&[]);
    assert!(spread > 0.05, "the test actions vary ({spread})");
}
