//! CDR compatibility against an independent implementation (rosbags).
//!
//! rosbags builds random messages of every registered type (edge cases
//! first: empty sequences, non-ASCII strings, NaN and infinities, extreme
//! integers, fixed covariance arrays, nested sequences of structs) and
//! serialises them. We decode its bytes to the same values, and encode the
//! same values to the same bytes. A wrong field order, a wrong encapsulation
//! header or a .msg text that differs from ROS 2 Jazzy's fails this test.

mod support;

use acro_msgs::registry;
use serde_yaml_ng::Value;
use std::process::Command;
use std::time::Duration;
use support::*;

fn same(a: &Value, b: &Value, path: &str) -> Result<(), String> {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let equal = match (x.as_i64(), y.as_i64(), x.as_u64(), y.as_u64()) {
                (Some(p), Some(q), _, _) => p == q,
                (_, _, Some(p), Some(q)) => p == q,
                _ => {
                    let (p, q) = (x.as_f64().unwrap(), y.as_f64().unwrap());
                    (p.is_nan() && q.is_nan()) || (p == q && p.is_sign_negative() == q.is_sign_negative())
                }
            };
            if equal { Ok(()) } else { Err(format!("{path}: ours {x:?}, rosbags {y:?}")) }
        }
        (Value::Sequence(x), Value::Sequence(y)) => {
            if x.len() != y.len() {
                return Err(format!("{path}: ours has {} items, rosbags {}", x.len(), y.len()));
            }
            x.iter().zip(y).enumerate().try_for_each(|(i, (p, q))| same(p, q, &format!("{path}[{i}]")))
        }
        (Value::Mapping(x), Value::Mapping(y)) => {
            let ours: Vec<_> = x.keys().collect();
            let theirs: Vec<_> = y.keys().collect();
            if ours != theirs {
                return Err(format!("{path}: fields (in order) ours {ours:?}, rosbags {theirs:?}"));
            }
            x.iter().try_for_each(|(k, v)| same(v, &y[k], &format!("{path}.{}", k.as_str().unwrap_or("?"))))
        }
        _ if a == b => Ok(()),
        _ => Err(format!("{path}: ours {a:?}, rosbags {b:?}")),
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unhex(text: &str) -> Vec<u8> {
    (0..text.len()).step_by(2).map(|i| u8::from_str_radix(&text[i..i + 2], 16).unwrap()).collect()
}

#[test]
fn every_type_matches_rosbags_both_ways() {
    let dir = scratch_dir("cdr_conformance");
    let defs: Vec<Value> = registry::all()
        .iter()
        .map(|d| {
            let mut m = serde_yaml_ng::Mapping::new();
            m.insert("name".into(), d.ros_name().into());
            m.insert("text".into(), d.text.into());
            Value::Mapping(m)
        })
        .collect();
    let defs_file = dir.join("defs.yaml");
    std::fs::write(&defs_file, serde_yaml_ng::to_string(&defs).unwrap()).unwrap();
    let corpus_file = dir.join("corpus.yaml");
    let mut generate = Command::new(python());
    generate.arg(peer_script("rosbags_cdr.py")).arg("--defs").arg(&defs_file).arg("--out").arg(&corpus_file).args(["--per-type", "12"]);
    run_ok("rosbags_cdr.py", generate, Duration::from_secs(120));

    let corpus: Vec<Value> = serde_yaml_ng::from_str(&std::fs::read_to_string(&corpus_file).unwrap()).unwrap();
    assert_eq!(corpus.len(), registry::all().len() * 12);
    let mut failures = Vec::new();
    for entry in &corpus {
        let type_name = entry["type"].as_str().unwrap();
        let case = entry["case"].as_u64().unwrap();
        let theirs = unhex(entry["cdr"].as_str().unwrap());
        let values = &entry["values"];
        match registry::decode_to_value(type_name, &theirs) {
            Ok(decoded) => {
                if let Err(e) = same(&decoded, values, type_name) {
                    failures.push(format!("decode case {case}: {e}"));
                }
            }
            Err(e) => failures.push(format!("decode {type_name} case {case}: {e}")),
        }
        match registry::encode_from_value(type_name, values) {
            Ok(ours) if ours == theirs => {}
            Ok(ours) => failures.push(format!("encode {type_name} case {case}: bytes differ\n  ours    {}\n  rosbags {}", hex(&ours), hex(&theirs))),
            Err(e) => failures.push(format!("encode {type_name} case {case}: {e}")),
        }
    }
    assert!(failures.is_empty(), "{} mismatches:\n{}", failures.len(), failures.join("\n"));
}
