#![no_main]
// The body is acrobotics::fuzz::cdr (nodes/acro/fuzz.rs).
libfuzzer_sys::fuzz_target!(|data: &[u8]| acrobotics::fuzz::cdr(data));
