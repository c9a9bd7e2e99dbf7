//! BVH bytes → `parse_bvh`, and what an import does next with a parsed file: world poses of
//! every frame and the conversion to Sinew's `SkeletonAnimation`.
#![no_main]

use libfuzzer_sys::fuzz_target;
use sinew_core::bvh::{BvhOptions, parse_bvh};
use sinew_core::skeleton_animation::SkeletonAnimation;

fuzz_target!(|data: &[u8]| {
    if let Ok(bvh) = parse_bvh(data, "fuzz.bvh", BvhOptions { drop_tpose: true }) {
        let _ = SkeletonAnimation::from_bvh(&bvh, "fuzz.bvh");
    }
});
