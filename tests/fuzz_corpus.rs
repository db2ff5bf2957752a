//! The fuzz corpus replayed on stable: every input in `fuzz/corpus/<target>/`
//! (the seeds from `fuzz/make_seeds.py`, what libFuzzer kept, and every
//! crash it found, once fixed) through its target's body in
//! `nodes/acro/fuzz.rs`. No input may panic, take more than 5 s, or ask
//! for a single allocation of 1 GiB or more (`BoundedAllocator` refuses it,
//! which aborts the test: an unbounded allocation from a length field).

use std::time::{Duration, Instant};

#[global_allocator]
static ALLOCATOR: acrobotics::fuzz::BoundedAllocator = acrobotics::fuzz::BoundedAllocator;

#[test]
fn every_corpus_input_returns_quickly_without_a_panic() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    // Relative paths in launch files resolve from the repository root, as the shipped ones do.
    std::env::set_current_dir(root).unwrap();
    let mut replayed = Vec::new();
    for (target, body) in acrobotics::fuzz::TARGETS {
        let folder = root.join("fuzz/corpus").join(target);
        let mut inputs: Vec<_> = std::fs::read_dir(&folder).unwrap_or_else(|e| panic!("{}: {e}", folder.display())).map(|e| e.unwrap().path()).collect();
        inputs.sort();
        assert!(inputs.iter().any(|p| p.file_name().unwrap().to_string_lossy().starts_with("seed_")), "{target}: no seeds (fuzz/make_seeds.py)");
        let mut slowest = (Duration::ZERO, String::new());
        for input in &inputs {
            // (A fuzzer running on the same folder may remove an input meanwhile.)
            let Ok(data) = std::fs::read(input) else { continue };
            let started = Instant::now();
            body(&data);
            let took = started.elapsed();
            assert!(took < Duration::from_secs(5), "{target}: {} took {took:?}", input.display());
            if took > slowest.0 {
                slowest = (took, input.file_name().unwrap().to_string_lossy().into_owned());
            }
        }
        replayed.push(format!("{target}: {} inputs, slowest {:?} ({})", inputs.len(), slowest.0, slowest.1));
    }
    eprintln!("{}", replayed.join("\n"));
}
