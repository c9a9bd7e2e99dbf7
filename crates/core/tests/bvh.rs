//! BVH reader tests. Fixtures: `tests/data/motions/bvh/` (origins in `tests/data/motions/README.md`).

use sinew_core::bvh::{Bvh, BvhOptions, Channel, Mat3, axis_rotation, mat_to_quat, parse_bvh, read_bvh};
use std::path::PathBuf;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../../tests/data/motions/bvh")
        .join(name)
}

fn bytes(name: &str) -> Vec<u8> {
    std::fs::read(data(name)).unwrap()
}

fn read(name: &str, drop_tpose: bool) -> Bvh {
    read_bvh(&data(name), BvhOptions { drop_tpose }).unwrap_or_else(|e| panic!("{e}"))
}

fn parse(text: &str) -> Result<Bvh, sinew_core::bvh::BvhError> {
    parse_bvh(text.as_bytes(), "test.bvh", BvhOptions::default())
}

/// (file, joints, end sites, channels, frames, frame time as printed)
const FIXTURES: [(&str, usize, usize, usize, usize, f64); 8] = [
    ("cmu_12_01_walk.bvh", 31, 7, 96, 524, 0.0083333),
    ("cmu_131_01_3dsmax.bvh", 31, 7, 96, 994, 0.0083333),
    ("cmu_131_01_3dsmax_scaled_m.bvh", 31, 7, 96, 995, 0.008333),
    ("odd/bvh_anim_test_simple.bvh", 2, 1, 9, 2, 0.033333333),
    ("odd/fairmotion_sinusoidal.bvh", 4, 0, 15, 120, 0.016666666666666666),
    ("odd/full_precision_frame_time.bvh", 2, 1, 9, 3, 0.0417083750417),
    ("odd/pybvh_standard_skeleton_1frame.bvh", 24, 5, 75, 1, 0.008333),
    ("odd/rotation_first_root.bvh", 4, 2, 15, 4, 0.04),
];

#[test]
fn every_fixture_parses_with_the_counts_in_the_file() {
    for (name, joints, ends, channels, frames, dt) in FIXTURES {
        let b = read(name, false);
        assert_eq!(b.skeleton.joints.len(), joints, "{name} joints");
        assert_eq!(
            b.skeleton.joints.iter().filter(|j| j.end_site.is_some()).count(),
            ends,
            "{name} end sites"
        );
        assert_eq!(b.skeleton.channel_count(), channels, "{name} channels");
        assert_eq!(b.motion.channel_count, channels, "{name} channels");
        assert_eq!(b.motion.frame_count, frames, "{name} frames");
        assert_eq!(b.motion.values.len(), frames * channels, "{name} values");
        assert_eq!(b.motion.frame_time, dt, "{name} frame time");
        assert!(!b.dropped_tpose);
        assert_eq!(b.skeleton.joints[0].parent, None);
        for (i, j) in b.skeleton.joints.iter().enumerate().skip(1) {
            assert!(j.parent.is_some_and(|p| p < i), "{name}: {} parent", j.name);
        }
        assert_eq!(b.world_positions().len(), frames);
    }
}

#[test]
fn fixture_details() {
    use Channel::*;
    let walk = read("cmu_12_01_walk.bvh", false);
    let root = &walk.skeleton.joints[0];
    assert_eq!(root.name, "Hips");
    assert_eq!(
        root.channels,
        [Xposition, Yposition, Zposition, Zrotation, Yrotation, Xrotation]
    );
    let lul = walk.skeleton.find("LeftUpLeg").unwrap();
    assert_eq!(walk.skeleton.joints[lul].offset, [2.10660, -1.59283, 1.11709]);
    assert_eq!(walk.skeleton.joints[lul].parent, walk.skeleton.find("LHipJoint"));
    assert_eq!(&walk.motion.frame(0).unwrap()[..3], &[0.0265, 16.2134, -25.4911]);
    assert_eq!(walk.motion.frame(523).unwrap()[95], 9.5953);
    assert!(walk.motion.frame(524).is_none());

    // Mixed orders in the 3dsMax release: 19 joints ZYX, 12 ZXY.
    let max = read("cmu_131_01_3dsmax.bvh", false);
    let zyx = max
        .skeleton
        .joints
        .iter()
        .filter(|j| j.channels.ends_with(&[Zrotation, Yrotation, Xrotation]))
        .count();
    let zxy = max
        .skeleton
        .joints
        .iter()
        .filter(|j| j.channels.ends_with(&[Zrotation, Xrotation, Yrotation]))
        .count();
    assert_eq!((zyx, zxy), (19, 12));

    let rf = read("odd/rotation_first_root.bvh", false);
    assert_eq!(
        rf.skeleton.joints[0].channels,
        [Zrotation, Xrotation, Yrotation, Xposition, Yposition, Zposition]
    );
    // Frame 0: root Z=5 X=-3 Y=0, position (10, 50, -20).
    let t = rf.skeleton.local_transform(0, rf.motion.frame(0).unwrap()).unwrap();
    assert_eq!(t.translation, [10.0, 50.0, -20.0]);
    assert_close(
        &t.rotation,
        &mul(&axis_rotation(2, 5.0), &axis_rotation(0, -3.0)),
        1e-14,
    );

    // A leaf JOINT with channels and no End Site.
    let fm = read("odd/fairmotion_sinusoidal.bvh", false);
    let leaf = &fm.skeleton.joints[3];
    assert_eq!(
        (leaf.name.as_str(), leaf.channels.len(), leaf.end_site),
        ("child3", 3, None)
    );
    assert_eq!(leaf.channel_start, 12);

    // A joint named "End" is a joint, not an End Site.
    let s = read("odd/bvh_anim_test_simple.bvh", false);
    assert_eq!(s.skeleton.joints[1].name, "End");
    assert_eq!(s.skeleton.joints[1].end_site, Some([0.0, 0.0, 30.0]));
}

#[test]
fn tpose_frame_of_the_cgspeed_release_is_dropped_on_request() {
    let all = read("cmu_12_01_walk.bvh", false);
    let cut = read("cmu_12_01_walk.bvh", true);
    assert!(cut.dropped_tpose);
    assert_eq!(cut.motion.frame_count, 523);
    assert_eq!(cut.motion.frame(0), all.motion.frame(1));
    assert_eq!(cut.motion.frame(522), all.motion.frame(523));
    // Real first frames are kept, including files whose frame 0 is all zeros or whole numbers.
    for (name, ..) in FIXTURES.iter().skip(1) {
        let b = read(name, true);
        assert!(!b.dropped_tpose, "{name}");
        assert_eq!(b.motion, read(name, false).motion, "{name}");
    }
}

fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut m = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            m[i][j] = (0..3).map(|k| a[i][k] * b[k][j]).sum();
        }
    }
    m
}

fn assert_close(a: &Mat3, b: &Mat3, tol: f64) {
    for i in 0..3 {
        for j in 0..3 {
            assert!((a[i][j] - b[i][j]).abs() <= tol, "{a:?} != {b:?}");
        }
    }
}

fn assert_vec(a: [f64; 3], b: [f64; 3], tol: f64) {
    assert!((0..3).all(|i| (a[i] - b[i]).abs() <= tol), "{a:?} != {b:?}");
}

#[test]
fn zero_rotation_frame_puts_joints_at_the_sum_of_offsets() {
    let b = read("odd/pybvh_standard_skeleton_1frame.bvh", false);
    let pose = b.pose(0).unwrap();
    let head = b.skeleton.find("Head").unwrap();
    // Hips → Spine → Spine1 → Spine2 → Spine3 → Neck → Neck1 → Head, offsets read from the file.
    let y = -0.38 - 0.69 - 0.35 + 0.0 + 0.51 + 0.16 + 0.33;
    let z = 4.0 + 3.9 + 3.94 + 3.96 + 5.1 + 1.88 + 1.85;
    assert_vec(pose.position[head], [0.0, y, z], 1e-12);
    assert_vec(pose.end_site[head].unwrap(), [0.0, y, z + 3.5], 1e-12);
    // The same holds for every joint: position = parent's position + offset.
    for (i, j) in b.skeleton.joints.iter().enumerate() {
        let parent = j.parent.map_or([0.0; 3], |p| pose.position[p]);
        assert_vec(
            pose.position[i],
            [
                parent[0] + j.offset[0],
                parent[1] + j.offset[1],
                parent[2] + j.offset[2],
            ],
            1e-12,
        );
    }
}

const TINY: &str = "HIERARCHY
ROOT r
{
  OFFSET 0 0 0
  CHANNELS 4 Xposition Yposition Zposition Zrotation
  JOINT a
  {
    OFFSET 1 0 0
    CHANNELS 1 Zrotation
    End Site
    {
      OFFSET 1 0 0
    }
  }
}
MOTION
Frames: 3
Frame Time: 0.5
0 0 0 0 0
10 0 0 90 0
10 0 0 90 90
";

#[test]
fn ninety_degree_rotations_move_children() {
    let b = parse(TINY).unwrap();
    let p0 = b.pose(0).unwrap();
    assert_vec(p0.position[1], [1.0, 0.0, 0.0], 1e-12);
    assert_vec(p0.end_site[1].unwrap(), [2.0, 0.0, 0.0], 1e-12);
    let p1 = b.pose(1).unwrap();
    assert_vec(p1.position[0], [10.0, 0.0, 0.0], 1e-12);
    assert_vec(p1.position[1], [10.0, 1.0, 0.0], 1e-12);
    assert_vec(p1.end_site[1].unwrap(), [10.0, 2.0, 0.0], 1e-12);
    let p2 = b.pose(2).unwrap();
    assert_vec(p2.position[1], [10.0, 1.0, 0.0], 1e-12);
    assert_vec(p2.end_site[1].unwrap(), [9.0, 1.0, 0.0], 1e-12);
    assert_close(
        &p2.rotation[1],
        &[[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]],
        1e-12,
    );
    assert_eq!(b.world_positions()[2][1], p2.position[1]);
}

fn one_joint(order: &str, values: &str) -> Bvh {
    let text = format!(
        "HIERARCHY\nROOT r\n{{\n OFFSET 0 0 0\n CHANNELS 3 {order}\n End Site\n {{\n OFFSET 0 1 0\n }}\n}}\nMOTION\nFrames: 1\nFrame Time: 0.1\n{values}\n"
    );
    parse(&text).unwrap()
}

#[test]
fn rotation_order_is_the_channel_order() {
    // ZXY with Z=90, X=90, Y=0: Rz(90)·Rx(90), multiplied out by hand.
    let zxy = one_joint("Zrotation Xrotation Yrotation", "90 90 0");
    let r = zxy.pose(0).unwrap().rotation[0];
    assert_close(&r, &[[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], 1e-12);
    // XYZ with X=90, Y=0, Z=90: Rx(90)·Rz(90).
    let xyz = one_joint("Xrotation Yrotation Zrotation", "90 0 90");
    let r = xyz.pose(0).unwrap().rotation[0];
    assert_close(&r, &[[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]], 1e-12);
    // Single axes, by hand (right-handed): Y(90) takes x to -z.
    let y = one_joint("Yrotation Xrotation Zrotation", "90 0 0")
        .pose(0)
        .unwrap()
        .rotation[0];
    assert_close(&y, &[[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]], 1e-12);
    // General angles: ZXY (30, 40, 50) is Rz(30)·Rx(40)·Ry(50), written out with sin/cos.
    let (a, b, c) = (30f64.to_radians(), 40f64.to_radians(), 50f64.to_radians());
    let rz = [[a.cos(), -a.sin(), 0.0], [a.sin(), a.cos(), 0.0], [0.0, 0.0, 1.0]];
    let rx = [[1.0, 0.0, 0.0], [0.0, b.cos(), -b.sin()], [0.0, b.sin(), b.cos()]];
    let ry = [[c.cos(), 0.0, c.sin()], [0.0, 1.0, 0.0], [-c.sin(), 0.0, c.cos()]];
    let r = one_joint("Zrotation Xrotation Yrotation", "30 40 50")
        .pose(0)
        .unwrap()
        .rotation[0];
    assert_close(&r, &mul(&mul(&rz, &rx), &ry), 1e-14);
    // The end site follows: R·(0,1,0) is the middle column.
    let e = one_joint("Zrotation Xrotation Yrotation", "30 40 50")
        .pose(0)
        .unwrap()
        .end_site[0]
        .unwrap();
    assert_vec(e, [r[0][1], r[1][1], r[2][1]], 1e-14);
    // Quaternion of Rz(90): (cos 45°, 0, 0, sin 45°).
    let q = mat_to_quat(&axis_rotation(2, 90.0));
    let h = std::f64::consts::FRAC_1_SQRT_2;
    assert!((q[0] - h).abs() < 1e-12 && q[1].abs() < 1e-12 && q[2].abs() < 1e-12 && (q[3] - h).abs() < 1e-12);
}

fn with_endings(lf: &[u8], mode: usize) -> Vec<u8> {
    let mut out = Vec::new();
    for (i, line) in lf.split(|&c| c == b'\n').enumerate() {
        if i > 0 {
            out.extend_from_slice(match (mode, i % 3) {
                (0, _) => b"\r\n".as_slice(),
                (1, _) => b"\r",
                (_, 0) => b"\n",
                (_, 1) => b"\r\n",
                _ => b"\r",
            });
        }
        out.extend_from_slice(line);
    }
    out
}

#[test]
fn crlf_cr_and_mixed_endings_parse_like_lf() {
    let opts = BvhOptions::default();
    for name in [
        "odd/rotation_first_root.bvh",
        "odd/fairmotion_sinusoidal.bvh",
        "cmu_131_01_3dsmax_scaled_m.bvh",
    ] {
        let lf = bytes(name);
        assert!(!lf.contains(&b'\r'));
        let want = parse_bvh(&lf, "x", opts).unwrap();
        for mode in 0..3 {
            let got = parse_bvh(&with_endings(&lf, mode), "x", opts).unwrap();
            assert_eq!(got, want, "{name} mode {mode}");
        }
    }
    // Errors name the same line whatever the endings.
    let bad = TINY.replace("10 0 0 90 90", "10 0 0 90 x");
    for mode in 0..3 {
        let e = parse_bvh(&with_endings(bad.as_bytes(), mode), "x", opts).unwrap_err();
        assert_eq!(e.line, 21, "mode {mode}: {e}");
    }
    // The CMU files themselves have mixed endings; the walk's CRLF-normalised copy parses the same.
    let walk = bytes("cmu_12_01_walk.bvh");
    let lf: Vec<u8> = walk.iter().copied().filter(|&c| c != b'\r').collect();
    assert_eq!(parse_bvh(&walk, "x", opts).unwrap(), parse_bvh(&lf, "x", opts).unwrap());
}

#[test]
fn value_count_mismatch_names_the_line() {
    // A frame line missing a value (line 20 holds the second frame).
    let e = parse(&TINY.replace("10 0 0 90 0\n", "10 0 0 90\n")).unwrap_err();
    assert_eq!(e.line, 20, "{e}");
    assert!(e.to_string().starts_with("test.bvh:20: "), "{e}");
    assert!(e.message.contains("4 values, expected 5"), "{e}");
    // A line with one value too many.
    let e = parse(&TINY.replace("10 0 0 90 0\n", "10 0 0 90 0 7\n")).unwrap_err();
    assert_eq!(e.line, 20, "{e}");
    // More lines than Frames: says.
    let e = parse(&format!("{TINY}1 2 3 4 5\n")).unwrap_err();
    assert_eq!(e.line, 22, "{e}");
    // Fewer lines than Frames: says.
    let e = parse(&TINY.replace("Frames: 3", "Frames: 4")).unwrap_err();
    assert_eq!(e.line, 21, "{e}");
    assert!(e.message.contains("Frames: 4"), "{e}");
    // A bad number names the line and column.
    let e = parse(&TINY.replace("10 0 0 90 0\n", "10 0 0 9O 0\n")).unwrap_err();
    assert_eq!(e.line, 20);
    assert!(e.message.contains("column 8") && e.message.contains("\"9O\""), "{e}");
    let e = parse(&TINY.replace("OFFSET 1 0 0\n    CHANNELS", "OFFSET 1 nan 0\n    CHANNELS")).unwrap_err();
    assert_eq!(e.line, 8, "{e}");
}

#[test]
fn other_errors() {
    for (text, line) in [
        ("", 1),
        ("HIERARCHY\n", 1),
        ("HIERARCHY\nROOT r\n{\n OFFSET 0 0 0\n", 4),
        (
            "HIERARCHY\nROOT r\n{\n OFFSET 0 0 0\n CHANNELS 3 Xrotation Xrotation Yrotation\n}\n",
            5,
        ),
        (
            "HIERARCHY\nROOT r\n{\n OFFSET 0 0 0\n CHANNELS 2 Xrotation Wrotation\n}\n",
            5,
        ),
        (
            "HIERARCHY\nROOT r\n{\n OFFSET 0 0 0\n CHANNELS 4294967296 Xrotation\n}\n",
            5,
        ),
        (
            "HIERARCHY\nROOT r\n{\n OFFSET 0 0 0\n CHANNELS 1 Xrotation\n}\nMOTION\nFrames: 99999999999999999\nFrame Time: 1\n0\n",
            10,
        ),
        (
            "HIERARCHY\nROOT r\n{\n OFFSET 0 0 0\n CHANNELS 2 Xrotation Yrotation\n}\nMOTION\nFrames: 18446744073709551615\nFrame Time: 1\n0 0\n",
            8,
        ),
        (
            "HIERARCHY\nROOT r\n{\n OFFSET 0 0 0\n CHANNELS 1 Xrotation\n}\nMOTION\nFrames: 1\nFrame Time: 0\n0\n",
            9,
        ),
        (
            "HIERARCHY\nROOT r\n{\n CHANNELS 1 Xrotation\n}\nMOTION\nFrames: 1\nFrame Time: 1\n0\n",
            5,
        ),
    ] {
        let e = parse(text).unwrap_err();
        assert_eq!(e.line, line, "{text:?}: {e}");
    }
    // Tolerated: lower-case keywords, brace on the name's line, blank lines, tabs.
    let ok = "hierarchy\n\n\troot  My Root {\n\toffset 0 0 0\n\tchannels 1 XROTATION\n}\n\nmotion\nframes: 1\nframe time: 0.1\n\n\t5\n\n";
    let b = parse(ok).unwrap();
    assert_eq!(b.skeleton.joints[0].name, "My Root");
    assert_eq!(b.motion.values, [5.0]);
}

/// xorshift64*, so the test needs no dependency.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_f491_4f6c_dd1d)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

#[test]
fn truncations_are_errors_and_nothing_panics() {
    let opts = BvhOptions { drop_tpose: true };
    for (name, ..) in FIXTURES {
        let full = bytes(name);
        // Cutting anywhere before the start of the last value loses at least one value.
        let end = full.len() - full.iter().rev().position(|c| c.is_ascii_whitespace()).unwrap_or(0);
        let last_start = full[..end]
            .iter()
            .rposition(|c| !c.is_ascii_whitespace())
            .map_or(0, |i| {
                full[..=i]
                    .iter()
                    .rposition(|c| c.is_ascii_whitespace())
                    .map_or(0, |j| j + 1)
            });
        for k in 0..50 {
            let cut = k * last_start / 50;
            let r = parse_bvh(&full[..cut], name, opts);
            assert!(r.is_err(), "{name} cut at {cut} parsed");
        }
    }
}

#[test]
fn byte_flips_and_garbage_never_panic() {
    let mut rng = Rng(0x9e37_79b9_7f4a_7c15);
    let opts = BvhOptions { drop_tpose: true };
    for name in [
        "odd/rotation_first_root.bvh",
        "odd/bvh_anim_test_simple.bvh",
        "odd/fairmotion_sinusoidal.bvh",
    ] {
        let full = bytes(name);
        for _ in 0..300 {
            let mut b = full.clone();
            for _ in 0..1 + rng.below(4) {
                let i = rng.below(b.len());
                b[i] ^= 1 << rng.below(8);
            }
            let _ = parse_bvh(&b, name, opts).map(|bvh| bvh.world_positions());
        }
        // Overwriting a non-space byte of the MOTION section with 0xFF (never valid in a label or
        // a number) is always an error.
        let motion = full.windows(6).position(|w| w == b"MOTION").unwrap();
        for _ in 0..100 {
            let mut b = full.clone();
            let i = loop {
                let i = motion + rng.below(b.len() - motion);
                if !b[i].is_ascii_whitespace() {
                    break i;
                }
            };
            b[i] = 0xff;
            assert!(parse_bvh(&b, name, opts).is_err(), "{name}: 0xFF at {i} parsed");
        }
    }
    for len in [0, 1, 7, 100, 4096] {
        let g: Vec<u8> = (0..len).map(|_| rng.next() as u8).collect();
        assert!(parse_bvh(&g, "garbage", opts).is_err());
        let mut h = b"HIERARCHY\nROOT a\n{\n".to_vec();
        h.extend_from_slice(&g);
        assert!(parse_bvh(&h, "garbage", opts).is_err());
    }
    // Deep nesting neither overflows the stack nor passes.
    let deep = "HIERARCHY\nROOT r\n{\nOFFSET 0 0 0\n".to_string() + &"JOINT j\n{\nOFFSET 0 0 0\n".repeat(200_000);
    assert!(parse(&deep).is_err());
}
