//! The fuzz targets' bodies: each takes arbitrary bytes the way the stack
//! takes that input, and must return (an error is fine) without a panic, a
//! hang or an unbounded allocation. `fuzz/` drives them with libFuzzer
//! (`cargo +nightly fuzz run <target>`); `tests/fuzz_corpus.rs` replays the
//! corpus in `fuzz/corpus/<target>/` on stable, in `./scripts/test`.

/// A target's body: takes any bytes, returns without a panic.
pub type Target = fn(&[u8]);

/// The targets by name, as `fuzz/corpus/` and `fuzz/fuzz_targets/` name them.
pub const TARGETS: [(&str, Target); 5] = [("cdr", cdr), ("launch_file", launch_file), ("course_file", course_file), ("onnx_model", onnx_model), ("mcap_bag", mcap_bag)];

/// A DDS sample of any registered type, decoded as `acro topic echo`, the
/// bag tools and every subscriber decode it. The input names its type
/// (`sensor_msgs/msg/JointState`, a NUL, then the CDR payload: what
/// `fuzz/make_seeds.py` writes from real samples); otherwise its first byte
/// picks one, so that random bytes reach every type.
pub fn cdr(data: &[u8]) {
    let named = data.iter().position(|b| *b == 0).and_then(|nul| {
        let name = std::str::from_utf8(&data[..nul]).ok()?;
        acro_msgs::registry::definition(name).ok()?;
        Some((name.to_string(), &data[nul + 1..]))
    });
    let (name, payload) = match named {
        Some(named) => named,
        None => {
            let Some((pick, payload)) = data.split_first() else { return };
            let types = acro_msgs::registry::all();
            (types[*pick as usize % types.len()].ros_name(), payload)
        }
    };
    let _ = acro_msgs::registry::decode_to_value(&name, payload);
}

/// A launch file: parsed, then every section checked by its node's own
/// config type, as `acro launch` does before it starts anything.
pub fn launch_file(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(file) = toml::from_str::<launcher::LaunchFile>(text) {
        let _ = file.check(&crate::node_kinds());
    }
}

/// A course file: parsed and built into terrain, gates and goals, as the
/// sim, the course node and `acro eval` do.
pub fn course_file(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else { return };
    if let Ok(course) = toml::from_str::<acro_terrain::course::CourseFile>(text) {
        let _ = course.build();
    }
}

/// A policy model: its metadata read and checked, and its graph read as the
/// portable engine reads it, as `PolicyRuntime::load` does (ONNX Runtime's
/// own parser is not ours to fuzz).
pub fn onnx_model(data: &[u8]) {
    let Ok(props) = acro_model::writer::read_metadata(data) else { return };
    let Ok(info) = acro_model::ModelInfo::from_props(&props) else { return };
    if info.check_against(&acro_model::ModelInfo::standard()).is_err() {
        return;
    }
    if let Ok(weights) = acro_model::read_standard_actor(data, &info) {
        let _ = acro_policy::portable::PortableActor::new(&weights, &info);
    }
}

/// An MCAP bag, as `acro bag info` / `play` / `check-replay` read it, with
/// each message decoded by its channel's type.
pub fn mcap_bag(data: &[u8]) {
    let Ok(bag) = bag_tools::bag_file::BagContents::parse(data, "fuzz.mcap") else { return };
    for message in &bag.messages {
        if let Some(channel) = bag.channels.get(&message.channel) {
            let _ = acro_msgs::registry::decode_to_value(&channel.schema_name, &message.data);
        }
    }
}

/// The global allocator of the fuzz targets and the corpus replay: a
/// single allocation of 1 GiB or more is refused (Rust then aborts, which
/// libFuzzer records as a crash). libFuzzer's own `-malloc_limit_mb` works
/// only with a sanitizer's allocator, and `scripts/fuzz` builds without
/// one; this catches a length field believed before it is checked (it
/// found mcap's 3.9 GB chunk-header string).
pub struct BoundedAllocator;

/// The largest single allocation an input may cause.
pub const LARGEST_ALLOCATION: usize = 1 << 30;

// SAFETY: forwards to the system allocator; a null pointer is the
// allocator contract's way to refuse.
unsafe impl std::alloc::GlobalAlloc for BoundedAllocator {
    unsafe fn alloc(&self, layout: std::alloc::Layout) -> *mut u8 {
        if layout.size() >= LARGEST_ALLOCATION {
            return std::ptr::null_mut();
        }
        unsafe { std::alloc::System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: std::alloc::Layout) {
        unsafe { std::alloc::System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: std::alloc::Layout, new_size: usize) -> *mut u8 {
        if new_size >= LARGEST_ALLOCATION {
            return std::ptr::null_mut();
        }
        unsafe { std::alloc::System.realloc(ptr, layout, new_size) }
    }
}
