//! `.vtp` (VTK PolyData XML) → `parse_vtp`: any input is a mesh or an error, never a panic; a
//! mesh's triangles index its points and there is one normal per point.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sinew_core::vtp::parse_vtp;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(mesh) = parse_vtp(text, "fuzz.vtp") {
        assert_eq!(mesh.normals.len(), mesh.positions.len());
        assert!(mesh.triangles.iter().flatten().all(|&i| (i as usize) < mesh.positions.len()));
    }
});
