//! glTF JSON or GLB bytes → `parse_gltf` (no external buffers), sampled at key times and at a
//! fixed rate.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sinew_core::gltf_import::{GltfImportOptions, parse_gltf};

fuzz_target!(|data: &[u8]| {
    let _ = parse_gltf(data, "fuzz.glb", None, &GltfImportOptions::default());
    let _ = parse_gltf(
        data,
        "fuzz.glb",
        None,
        &GltfImportOptions {
            clip: None,
            fps: Some(30.0),
        },
    );
});
