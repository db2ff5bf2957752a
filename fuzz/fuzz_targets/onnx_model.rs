#![no_main]
// The body is acrobotics::fuzz::onnx_model (nodes/acro/fuzz.rs).
libfuzzer_sys::fuzz_target!(|data: &[u8]| acrobotics::fuzz::onnx_model(data));
