#![no_main]
// The body is acrobotics::fuzz::mcap_bag (nodes/acro/fuzz.rs).
#[global_allocator]
static ALLOCATOR: acrobotics::fuzz::BoundedAllocator = acrobotics::fuzz::BoundedAllocator;
libfuzzer_sys::fuzz_target!(|data: &[u8]| acrobotics::fuzz::mcap_bag(data));
