#![no_main]
// The body is acrobotics::fuzz::course_file (nodes/acro/fuzz.rs).
libfuzzer_sys::fuzz_target!(|data: &[u8]| acrobotics::fuzz::course_file(data));
