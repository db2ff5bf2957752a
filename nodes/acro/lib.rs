//! What the `acro` binary shares with the fuzz targets (`fuzz/`) and the
//! corpus replay (`tests/fuzz_corpus.rs`): the node kinds a launch file may
//! name, and one entry point per input a user or the network hands the
//! stack.

pub mod fuzz;

/// The nodes a launch file can name, each with its section's check: the
/// launcher gets them from here and imports no node crate.
pub fn node_kinds() -> [launcher::NodeKind; 5] {
    use launcher::NodeKind;
    [
        NodeKind::configured::<sim_driver::SimDriverConfig>("sim"),
        NodeKind::configured::<policy_node::PolicyConfig>("policy"),
        NodeKind::configured::<course_node::CourseConfig>("course"),
        NodeKind::configured::<bridge_node::BridgeConfig>("bridge"),
        NodeKind::checked_by("bag", |section| bag_tools::check_args(&launcher::file::bag_args(section)?)),
    ]
}
