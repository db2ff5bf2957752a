// ONNX protobuf types from onnx.proto (Apache-2.0, from the onnx wheel),
// compiled by protox so that no `protoc` binary is needed.
fn main() {
    let proto = "proto/onnx.proto";
    println!("cargo:rerun-if-changed={proto}");
    let descriptors = protox::compile([proto], ["proto"]).expect("compile onnx.proto");
    prost_build::Config::new().compile_fds(descriptors).expect("generate ONNX types");
}
