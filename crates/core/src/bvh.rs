//! BVH (Biovision Hierarchy) motion-capture reader, with forward kinematics.
//!
//! The parser is hand-written and never panics: it works on raw bytes (binary garbage is an error,
//! not a crash), uses an explicit stack for nested joints (no recursion, so deep nesting cannot
//! overflow the stack) and caps every allocation by the size of the input.
//!
//! Tolerated: LF, CRLF, CR and mixed line endings; tabs and extra blank lines; a UTF-8 byte-order
//! mark; keywords and channel names in any letter case; channels in any order and any subset per
//! joint (a root may list its rotations before its positions); a leaf `JOINT` without `End Site`;
//! a brace on the same line as the joint name; several `ROOT`s.
//!
//! Rejected, with `FILE:LINE: message`: a frame line whose value count is not the skeleton's channel
//! count, a number of frame lines that differs from `Frames:`, an invalid or non-finite number
//! (the message gives the column and the token), unknown keywords, unbalanced braces, duplicate
//! channels in one joint, a `Frames:` × channels product that overflows.
//!
//! Conventions: angles in the file are degrees. A joint's local rotation is the product of its
//! rotation channels in the order they are listed, `R = R_c1(a1) · R_c2(a2) · R_c3(a3)` (intrinsic
//! rotations, column vectors, right-handed axis rotations). Its local translation is its `OFFSET`
//! plus its position channels. World transforms are `R_w = R_w(parent) · R`,
//! `p_w = p_w(parent) + R_w(parent) · t`.

use std::fmt;
use std::path::Path;

/// A 3×3 matrix, row-major: `m[row][column]`. It acts on column vectors.
pub type Mat3 = [[f64; 3]; 3];

/// The 3×3 identity.
pub const IDENTITY: Mat3 = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];

/// One BVH channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    Xposition,
    Yposition,
    Zposition,
    Xrotation,
    Yrotation,
    Zrotation,
}

impl Channel {
    /// The axis, 0 = X, 1 = Y, 2 = Z.
    pub fn axis(self) -> usize {
        match self {
            Channel::Xposition | Channel::Xrotation => 0,
            Channel::Yposition | Channel::Yrotation => 1,
            Channel::Zposition | Channel::Zrotation => 2,
        }
    }

    /// Whether this is a rotation channel (degrees) rather than a position channel.
    pub fn is_rotation(self) -> bool {
        matches!(self, Channel::Xrotation | Channel::Yrotation | Channel::Zrotation)
    }

    /// The channel named `name`, compared without regard to letter case.
    pub fn from_name(name: &[u8]) -> Option<Channel> {
        const NAMES: [(&str, Channel); 6] = [
            ("xposition", Channel::Xposition),
            ("yposition", Channel::Yposition),
            ("zposition", Channel::Zposition),
            ("xrotation", Channel::Xrotation),
            ("yrotation", Channel::Yrotation),
            ("zrotation", Channel::Zrotation),
        ];
        NAMES
            .iter()
            .find(|(n, _)| name.eq_ignore_ascii_case(n.as_bytes()))
            .map(|&(_, c)| c)
    }

    /// The name as BVH files spell it.
    pub fn name(self) -> &'static str {
        match self {
            Channel::Xposition => "Xposition",
            Channel::Yposition => "Yposition",
            Channel::Zposition => "Zposition",
            Channel::Xrotation => "Xrotation",
            Channel::Yrotation => "Yrotation",
            Channel::Zrotation => "Zrotation",
        }
    }
}

/// One `ROOT` or `JOINT`.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhJoint {
    pub name: String,
    /// Index of the parent joint in [`BvhSkeleton::joints`]; `None` for a root. Parents always
    /// come before their children.
    pub parent: Option<usize>,
    pub offset: [f64; 3],
    /// The channels in the order the file lists them (and the frame lines hold them).
    pub channels: Vec<Channel>,
    /// Index of this joint's first value within a frame.
    pub channel_start: usize,
    /// The `End Site` offset, if the joint has one.
    pub end_site: Option<[f64; 3]>,
}

/// The `HIERARCHY` section: joints in file (depth-first) order.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhSkeleton {
    pub joints: Vec<BvhJoint>,
}

/// The `MOTION` section: `frame_count` frames of `channel_count` values, stored flat.
#[derive(Debug, Clone, PartialEq)]
pub struct BvhMotion {
    /// Seconds per frame, exactly as printed (not snapped to a nominal rate).
    pub frame_time: f64,
    pub frame_count: usize,
    pub channel_count: usize,
    /// `frame_count × channel_count` values, frame after frame.
    pub values: Vec<f64>,
}

impl BvhMotion {
    /// The values of frame `i` (one per channel), or `None` past the end.
    pub fn frame(&self, i: usize) -> Option<&[f64]> {
        if i >= self.frame_count {
            return None;
        }
        let start = i.checked_mul(self.channel_count)?;
        self.values.get(start..start.checked_add(self.channel_count)?)
    }

    /// Iterates over the frames.
    pub fn frames(&self) -> impl Iterator<Item = &[f64]> + '_ {
        (0..self.frame_count).filter_map(move |i| self.frame(i))
    }
}

/// Reading options.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BvhOptions {
    /// Drop the synthetic T-pose first frame of the cgspeed CMU release when it is detected
    /// (see [`is_cgspeed_tpose`] for the rule).
    pub drop_tpose: bool,
}

/// A parsed BVH file.
#[derive(Debug, Clone, PartialEq)]
pub struct Bvh {
    pub skeleton: BvhSkeleton,
    pub motion: BvhMotion,
    /// True when a synthetic T-pose first frame was detected and dropped.
    pub dropped_tpose: bool,
}

/// A joint's transform relative to its parent for one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalTransform {
    pub rotation: Mat3,
    pub translation: [f64; 3],
}

/// World transforms of every joint for one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Pose {
    /// World rotation of each joint.
    pub rotation: Vec<Mat3>,
    /// World position of each joint.
    pub position: Vec<[f64; 3]>,
    /// World position of each joint's end site, where it has one.
    pub end_site: Vec<Option<[f64; 3]>>,
}

/// A read error: the file (or the name given to [`parse_bvh`]), the 1-based line (0 when the file
/// could not be read at all) and what is wrong. Displays as `FILE:LINE: message`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BvhError {
    pub source: String,
    pub line: usize,
    pub message: String,
}

impl fmt::Display for BvhError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}: {}", self.source, self.line, self.message)
    }
}

impl std::error::Error for BvhError {}

/// The rotation by `degrees` about axis `axis` (0 = X, 1 = Y, 2 = Z; anything else gives the
/// identity).
pub fn axis_rotation(axis: usize, degrees: f64) -> Mat3 {
    let (s, c) = degrees.to_radians().sin_cos();
    match axis {
        0 => [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]],
        1 => [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]],
        2 => [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]],
        _ => IDENTITY,
    }
}

/// `a · b`.
pub fn mat_mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut m = [[0.0; 3]; 3];
    for (i, row) in m.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    m
}

/// `m · v`.
pub fn mat_vec(m: &Mat3, v: &[f64; 3]) -> [f64; 3] {
    [
        m[0][0] * v[0] + m[0][1] * v[1] + m[0][2] * v[2],
        m[1][0] * v[0] + m[1][1] * v[1] + m[1][2] * v[2],
        m[2][0] * v[0] + m[2][1] * v[1] + m[2][2] * v[2],
    ]
}

/// The unit quaternion `[w, x, y, z]` (with `w ≥ 0`) of a rotation matrix.
pub fn mat_to_quat(m: &Mat3) -> [f64; 4] {
    let tr = m[0][0] + m[1][1] + m[2][2];
    let q = if tr > 0.0 {
        let s = (tr + 1.0).sqrt() * 2.0;
        [
            0.25 * s,
            (m[2][1] - m[1][2]) / s,
            (m[0][2] - m[2][0]) / s,
            (m[1][0] - m[0][1]) / s,
        ]
    } else if m[0][0] > m[1][1] && m[0][0] > m[2][2] {
        let s = (1.0 + m[0][0] - m[1][1] - m[2][2]).sqrt() * 2.0;
        [
            (m[2][1] - m[1][2]) / s,
            0.25 * s,
            (m[0][1] + m[1][0]) / s,
            (m[0][2] + m[2][0]) / s,
        ]
    } else if m[1][1] > m[2][2] {
        let s = (1.0 + m[1][1] - m[0][0] - m[2][2]).sqrt() * 2.0;
        [
            (m[0][2] - m[2][0]) / s,
            (m[0][1] + m[1][0]) / s,
            0.25 * s,
            (m[1][2] + m[2][1]) / s,
        ]
    } else {
        let s = (1.0 + m[2][2] - m[0][0] - m[1][1]).sqrt() * 2.0;
        [
            (m[1][0] - m[0][1]) / s,
            (m[0][2] + m[2][0]) / s,
            (m[1][2] + m[2][1]) / s,
            0.25 * s,
        ]
    };
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let sign = if q[0] < 0.0 { -1.0 } else { 1.0 };
    if n > 0.0 && n.is_finite() {
        [sign * q[0] / n, sign * q[1] / n, sign * q[2] / n, sign * q[3] / n]
    } else {
        [1.0, 0.0, 0.0, 0.0]
    }
}

impl BvhSkeleton {
    /// The number of values in one frame (the sum of every joint's channels).
    pub fn channel_count(&self) -> usize {
        self.joints.iter().map(|j| j.channels.len()).sum()
    }

    /// The index of the joint named `name`.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j.name == name)
    }

    /// Joint `joint`'s local rotation and translation for the frame `frame`. `None` when the joint
    /// does not exist or the frame is too short for its channels.
    pub fn local_transform(&self, joint: usize, frame: &[f64]) -> Option<LocalTransform> {
        let j = self.joints.get(joint)?;
        let end = j.channel_start.checked_add(j.channels.len())?;
        let values = frame.get(j.channel_start..end)?;
        let mut rotation = IDENTITY;
        let mut translation = j.offset;
        for (&ch, &v) in j.channels.iter().zip(values) {
            if ch.is_rotation() {
                rotation = mat_mul(&rotation, &axis_rotation(ch.axis(), v));
            } else {
                translation[ch.axis()] += v;
            }
        }
        Some(LocalTransform { rotation, translation })
    }

    /// Forward kinematics: every joint's world rotation and position (and end-site position) for
    /// the frame `frame`. `None` when the frame is too short or a parent index is not that of an
    /// earlier joint.
    pub fn forward_kinematics(&self, frame: &[f64]) -> Option<Pose> {
        let n = self.joints.len();
        let mut pose = Pose {
            rotation: Vec::with_capacity(n),
            position: Vec::with_capacity(n),
            end_site: Vec::with_capacity(n),
        };
        for (i, j) in self.joints.iter().enumerate() {
            let local = self.local_transform(i, frame)?;
            let (rw, pw) = match j.parent {
                None => (local.rotation, local.translation),
                Some(p) if p < i => {
                    let pr = pose.rotation.get(p)?;
                    let pp = pose.position.get(p)?;
                    let t = mat_vec(pr, &local.translation);
                    (mat_mul(pr, &local.rotation), [pp[0] + t[0], pp[1] + t[1], pp[2] + t[2]])
                }
                Some(_) => return None,
            };
            let end = j.end_site.map(|e| {
                let t = mat_vec(&rw, &e);
                [pw[0] + t[0], pw[1] + t[1], pw[2] + t[2]]
            });
            pose.rotation.push(rw);
            pose.position.push(pw);
            pose.end_site.push(end);
        }
        Some(pose)
    }
}

impl Bvh {
    /// Forward kinematics for frame `i`.
    pub fn pose(&self, i: usize) -> Option<Pose> {
        self.skeleton.forward_kinematics(self.motion.frame(i)?)
    }

    /// World positions of every joint, frame by frame: `result[frame][joint]`.
    pub fn world_positions(&self) -> Vec<Vec<[f64; 3]>> {
        self.motion
            .frames()
            .filter_map(|f| self.skeleton.forward_kinematics(f).map(|p| p.position))
            .collect()
    }
}

/// Reads and parses the BVH file at `path`.
pub fn read_bvh(path: &Path, options: BvhOptions) -> Result<Bvh, BvhError> {
    let source = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| BvhError {
        source: source.clone(),
        line: 0,
        message: e.to_string(),
    })?;
    parse_bvh(&bytes, &source, options)
}

/// Parses BVH text (any bytes); `source` names it in errors.
pub fn parse_bvh(bytes: &[u8], source: &str, options: BvhOptions) -> Result<Bvh, BvhError> {
    let mut p = Parser {
        lx: Lexer::new(bytes),
        source,
    };
    let skeleton = p.hierarchy()?;
    let mut motion = p.motion(skeleton.channel_count())?;
    let dropped_tpose = options.drop_tpose && is_cgspeed_tpose(&skeleton, &motion);
    if dropped_tpose {
        motion.values.drain(..motion.channel_count);
        motion.frame_count -= 1;
    }
    Ok(Bvh {
        skeleton,
        motion,
        dropped_tpose,
    })
}

/// Whether frame 0 is the synthetic T-pose that the cgspeed conversion of the CMU database adds.
///
/// The rule (all must hold), measured on `cmu_12_01_walk.bvh`, whose first frame is
/// `0.0265 16.2134 -25.4911 0 0 0 0 0 0 -21 0 0 …` while the second is real capture:
/// 1. there are at least two frames and the first joint is a root with at least one position and
///    one rotation channel;
/// 2. the root's position values in frame 0 equal those of frame 1 exactly (the converter copies
///    them);
/// 3. the root's rotation values in frame 0 are all exactly zero;
/// 4. every rotation value in frame 0 is a whole number of degrees (the T-pose is written as
///    integers such as `0`, `-21`, `21`, `-16` — it is *not* all zeros: the arms and feet are
///    posed);
/// 5. frame 1 has at least one rotation value that is not a whole number (it is real motion).
pub fn is_cgspeed_tpose(skeleton: &BvhSkeleton, motion: &BvhMotion) -> bool {
    let (Some(f0), Some(f1)) = (motion.frame(0), motion.frame(1)) else {
        return false;
    };
    let Some(root) = skeleton.joints.first() else {
        return false;
    };
    if root.parent.is_some()
        || !root.channels.iter().any(|c| c.is_rotation())
        || !root.channels.iter().any(|c| !c.is_rotation())
    {
        return false;
    }
    for (k, ch) in root.channels.iter().enumerate() {
        let i = root.channel_start + k;
        let (Some(&a), Some(&b)) = (f0.get(i), f1.get(i)) else {
            return false;
        };
        if ch.is_rotation() {
            if a != 0.0 {
                return false;
            }
        } else if a != b {
            return false;
        }
    }
    let rotation_values = |f: &'_ [f64]| -> Vec<f64> {
        skeleton
            .joints
            .iter()
            .flat_map(|j| {
                j.channels
                    .iter()
                    .enumerate()
                    .filter(|(_, c)| c.is_rotation())
                    .filter_map(|(k, _)| f.get(j.channel_start + k).copied())
                    .collect::<Vec<_>>()
            })
            .collect()
    };
    let whole = |v: &f64| v.fract() == 0.0;
    rotation_values(f0).iter().all(whole) && !rotation_values(f1).iter().all(whole)
}

// ---------------------------------------------------------------------------------------------
// Lexer

#[derive(Debug, Clone, Copy)]
struct Tok {
    start: usize,
    end: usize,
    line: usize,
    col: usize,
}

struct Lexer<'a> {
    b: &'a [u8],
    pos: usize,
    line: usize,
    line_start: usize,
    peeked: Option<Tok>,
    last_line: usize,
}

fn is_space(c: u8) -> bool {
    matches!(c, b' ' | b'\t' | b'\r' | b'\n' | 0x0b | 0x0c)
}

fn is_brace(c: u8) -> bool {
    c == b'{' || c == b'}'
}

impl<'a> Lexer<'a> {
    fn new(b: &'a [u8]) -> Self {
        let pos = if b.starts_with(&[0xef, 0xbb, 0xbf]) { 3 } else { 0 };
        Lexer {
            b,
            pos,
            line: 1,
            line_start: pos,
            peeked: None,
            last_line: 1,
        }
    }

    fn lex(&mut self) -> Option<Tok> {
        while let Some(&c) = self.b.get(self.pos) {
            match c {
                b'\r' => {
                    self.line += 1;
                    self.line_start = self.pos + 1;
                }
                b'\n' => {
                    if self.pos == 0 || self.b.get(self.pos - 1) != Some(&b'\r') {
                        self.line += 1;
                    }
                    self.line_start = self.pos + 1;
                }
                c if is_space(c) => {}
                _ => break,
            }
            self.pos += 1;
        }
        let start = self.pos;
        let first = *self.b.get(start)?;
        if is_brace(first) {
            self.pos += 1;
        } else {
            while let Some(&c) = self.b.get(self.pos) {
                if is_space(c) || is_brace(c) {
                    break;
                }
                self.pos += 1;
            }
        }
        Some(Tok {
            start,
            end: self.pos,
            line: self.line,
            col: start - self.line_start + 1,
        })
    }

    fn next(&mut self) -> Option<Tok> {
        let t = self.peeked.take().or_else(|| self.lex());
        if let Some(t) = t {
            self.last_line = t.line;
        }
        t
    }

    fn peek(&mut self) -> Option<Tok> {
        if self.peeked.is_none() {
            self.peeked = self.lex();
        }
        self.peeked
    }

    fn text(&self, t: Tok) -> &'a [u8] {
        self.b.get(t.start..t.end).unwrap_or(&[])
    }

    fn remaining(&self) -> usize {
        let p = self.peeked.map_or(self.pos, |t| t.start);
        self.b.len().saturating_sub(p)
    }
}

fn show(t: &[u8]) -> String {
    let s = String::from_utf8_lossy(t);
    if s.chars().count() > 40 {
        format!("{}…", s.chars().take(40).collect::<String>())
    } else {
        s.into_owned()
    }
}

// ---------------------------------------------------------------------------------------------
// Parser

struct Parser<'a, 's> {
    lx: Lexer<'a>,
    source: &'s str,
}

enum Open {
    Joint(usize),
    EndSite {
        joint: usize,
        offset: Option<[f64; 3]>,
        line: usize,
    },
}

impl Parser<'_, '_> {
    fn err(&self, line: usize, message: impl Into<String>) -> BvhError {
        BvhError {
            source: self.source.to_string(),
            line,
            message: message.into(),
        }
    }

    fn eof(&self, what: &str) -> BvhError {
        self.err(self.lx.last_line, format!("file ends where {what} was expected"))
    }

    fn next(&mut self, what: &str) -> Result<Tok, BvhError> {
        self.lx.next().ok_or_else(|| self.eof(what))
    }

    fn is(&self, t: Tok, word: &str) -> bool {
        self.lx.text(t).eq_ignore_ascii_case(word.as_bytes())
    }

    fn expect(&mut self, word: &str) -> Result<Tok, BvhError> {
        let t = self.next(&format!("`{word}`"))?;
        if self.is(t, word) {
            Ok(t)
        } else {
            Err(self.err(
                t.line,
                format!(
                    "column {}: expected `{word}`, found \"{}\"",
                    t.col,
                    show(self.lx.text(t))
                ),
            ))
        }
    }

    fn number(&mut self, what: &str) -> Result<f64, BvhError> {
        let t = self.next(what)?;
        self.parse_number(t, what)
    }

    fn parse_number(&self, t: Tok, what: &str) -> Result<f64, BvhError> {
        let text = self.lx.text(t);
        match std::str::from_utf8(text).ok().and_then(|s| s.parse::<f64>().ok()) {
            Some(v) if v.is_finite() => Ok(v),
            _ => Err(self.err(
                t.line,
                format!("column {}: invalid number \"{}\" ({what})", t.col, show(text)),
            )),
        }
    }

    fn integer(&mut self, what: &str) -> Result<(usize, Tok), BvhError> {
        let t = self.next(what)?;
        let text = self.lx.text(t);
        match std::str::from_utf8(text).ok().and_then(|s| s.parse::<usize>().ok()) {
            Some(v) => Ok((v, t)),
            None => Err(self.err(
                t.line,
                format!("column {}: invalid count \"{}\" ({what})", t.col, show(text)),
            )),
        }
    }

    /// The joint name after `ROOT`/`JOINT`: the rest of the keyword's line, up to a `{`.
    fn joint_name(&mut self, kw: Tok) -> Result<String, BvhError> {
        let mut parts: Vec<String> = Vec::new();
        while let Some(t) = self.lx.peek() {
            if t.line != kw.line || self.lx.text(t) == b"{" || self.lx.text(t) == b"}" {
                break;
            }
            self.lx.next();
            parts.push(String::from_utf8_lossy(self.lx.text(t)).into_owned());
        }
        if parts.is_empty() {
            return Err(self.err(kw.line, format!("`{}` without a joint name", show(self.lx.text(kw)))));
        }
        Ok(parts.join(" "))
    }

    fn offset(&mut self) -> Result<[f64; 3], BvhError> {
        Ok([
            self.number("OFFSET x")?,
            self.number("OFFSET y")?,
            self.number("OFFSET z")?,
        ])
    }

    fn open_joint(&mut self, kw: Tok, parent: Option<usize>, joints: &mut Vec<BvhJoint>) -> Result<usize, BvhError> {
        let name = self.joint_name(kw)?;
        self.expect("{")?;
        joints.push(BvhJoint {
            name,
            parent,
            offset: [0.0; 3],
            channels: Vec::new(),
            channel_start: 0,
            end_site: None,
        });
        Ok(joints.len() - 1)
    }

    fn hierarchy(&mut self) -> Result<BvhSkeleton, BvhError> {
        self.expect("HIERARCHY")?;
        let mut joints: Vec<BvhJoint> = Vec::new();
        // Per joint: whether OFFSET and CHANNELS have been seen.
        let mut seen: Vec<(bool, bool)> = Vec::new();
        let mut stack: Vec<Open> = Vec::new();
        loop {
            let Some(t) = self.lx.next() else {
                return Err(match stack.last() {
                    Some(Open::Joint(j)) => {
                        let name = joints.get(*j).map_or("", |j| j.name.as_str());
                        self.err(
                            self.lx.last_line,
                            format!("file ends inside joint \"{name}\" (missing `}}`)"),
                        )
                    }
                    Some(Open::EndSite { .. }) => self.err(self.lx.last_line, "file ends inside an End Site"),
                    None => self.eof("`ROOT` or `MOTION`"),
                });
            };
            let found = || show(self.lx.text(t));
            match stack.last_mut() {
                None => {
                    if self.is(t, "ROOT") {
                        let j = self.open_joint(t, None, &mut joints)?;
                        seen.push((false, false));
                        stack.push(Open::Joint(j));
                    } else if self.is(t, "MOTION") {
                        if joints.is_empty() {
                            return Err(self.err(t.line, "`MOTION` before any `ROOT`"));
                        }
                        break;
                    } else {
                        return Err(self.err(t.line, format!("expected `ROOT` or `MOTION`, found \"{}\"", found())));
                    }
                }
                Some(Open::Joint(j)) => {
                    let j = *j;
                    if self.is(t, "OFFSET") {
                        if seen[j].0 {
                            return Err(self.err(t.line, format!("second OFFSET in joint \"{}\"", joints[j].name)));
                        }
                        joints[j].offset = self.offset()?;
                        seen[j].0 = true;
                    } else if self.is(t, "CHANNELS") {
                        if seen[j].1 {
                            return Err(self.err(t.line, format!("second CHANNELS in joint \"{}\"", joints[j].name)));
                        }
                        seen[j].1 = true;
                        let (n, nt) = self.integer("CHANNELS count")?;
                        if n > 6 {
                            return Err(self.err(nt.line, format!("CHANNELS {n}: a joint has at most 6 channels")));
                        }
                        for _ in 0..n {
                            let c = self.next("a channel name")?;
                            let Some(ch) = Channel::from_name(self.lx.text(c)) else {
                                return Err(self.err(
                                    c.line,
                                    format!("column {}: unknown channel \"{}\"", c.col, show(self.lx.text(c))),
                                ));
                            };
                            if joints[j].channels.contains(&ch) {
                                return Err(self.err(c.line, format!("duplicate channel {}", ch.name())));
                            }
                            joints[j].channels.push(ch);
                        }
                    } else if self.is(t, "JOINT") {
                        let c = self.open_joint(t, Some(j), &mut joints)?;
                        seen.push((false, false));
                        stack.push(Open::Joint(c));
                    } else if self.is(t, "End") {
                        self.expect("Site")?;
                        self.expect("{")?;
                        if joints[j].end_site.is_some() {
                            return Err(self.err(t.line, format!("second End Site in joint \"{}\"", joints[j].name)));
                        }
                        stack.push(Open::EndSite {
                            joint: j,
                            offset: None,
                            line: t.line,
                        });
                    } else if self.lx.text(t) == b"}" {
                        if !seen[j].0 {
                            return Err(self.err(t.line, format!("joint \"{}\" has no OFFSET", joints[j].name)));
                        }
                        stack.pop();
                    } else {
                        return Err(self.err(
                            t.line,
                            format!(
                                "column {}: expected OFFSET, CHANNELS, JOINT, End Site or `}}`, found \"{}\"",
                                t.col,
                                found()
                            ),
                        ));
                    }
                }
                Some(Open::EndSite { joint, offset, line }) => {
                    let (joint, line) = (*joint, *line);
                    if self.is(t, "OFFSET") {
                        if offset.is_some() {
                            return Err(self.err(t.line, "second OFFSET in an End Site"));
                        }
                        let o = self.offset()?;
                        if let Some(Open::EndSite { offset, .. }) = stack.last_mut() {
                            *offset = Some(o);
                        }
                    } else if self.lx.text(t) == b"}" {
                        let Some(o) = *offset else {
                            return Err(self.err(line, "End Site has no OFFSET"));
                        };
                        joints[joint].end_site = Some(o);
                        stack.pop();
                    } else {
                        return Err(self.err(
                            t.line,
                            format!(
                                "column {}: expected OFFSET or `}}` in End Site, found \"{}\"",
                                t.col,
                                found()
                            ),
                        ));
                    }
                }
            }
        }
        let mut start = 0;
        for j in &mut joints {
            j.channel_start = start;
            start += j.channels.len();
        }
        Ok(BvhSkeleton { joints })
    }

    /// `Frames:` or `Frames` `:` (and likewise `Frame Time:`), case-insensitively.
    fn label(&mut self, words: &[&str]) -> Result<Tok, BvhError> {
        let label = format!("{}:", words.join(" "));
        let mut first = None;
        for (i, w) in words.iter().enumerate() {
            let t = self.next(&format!("`{label}`"))?;
            first.get_or_insert(t);
            let text = self.lx.text(t);
            let last = i + 1 == words.len();
            if last
                && text.len() == w.len() + 1
                && text.ends_with(b":")
                && text[..w.len()].eq_ignore_ascii_case(w.as_bytes())
            {
                return Ok(t);
            }
            if !text.eq_ignore_ascii_case(w.as_bytes()) {
                return Err(self.err(
                    t.line,
                    format!("column {}: expected `{label}`, found \"{}\"", t.col, show(text)),
                ));
            }
        }
        self.expect(":")?;
        Ok(first.unwrap_or(Tok {
            start: 0,
            end: 0,
            line: self.lx.last_line,
            col: 1,
        }))
    }

    fn motion(&mut self, channel_count: usize) -> Result<BvhMotion, BvhError> {
        let frames_tok = self.label(&["Frames"])?;
        let (frame_count, _) = self.integer("Frames")?;
        let frames_line = frames_tok.line;
        self.label(&["Frame", "Time"])?;
        let ft = self.next("the frame time")?;
        let frame_time = self.parse_number(ft, "Frame Time")?;
        if frame_time <= 0.0 {
            return Err(self.err(ft.line, format!("Frame Time {frame_time} is not positive")));
        }
        let Some(total) = frame_count.checked_mul(channel_count) else {
            return Err(self.err(
                frames_line,
                format!("Frames: {frame_count} × {channel_count} channels overflows"),
            ));
        };
        // Every value needs at least one byte and a separator (the last needs none), so the rest
        // of the file caps the allocation; a short file is reported line by line below.
        let mut values = Vec::with_capacity(total.min(self.lx.remaining() / 2 + 1));
        let mut lines = 0usize;
        let mut cur_line = 0usize;
        let mut in_line = 0usize;
        while let Some(t) = self.lx.next() {
            if lines == 0 || t.line != cur_line {
                if lines > 0 && in_line != channel_count {
                    return Err(self.short_frame(cur_line, lines, in_line, channel_count));
                }
                if lines == frame_count {
                    return Err(self.err(
                        t.line,
                        format!("more frame lines than `Frames: {frame_count}` (line {frames_line}) announces"),
                    ));
                }
                lines += 1;
                cur_line = t.line;
                in_line = 0;
            }
            if in_line == channel_count {
                return Err(self.err(
                    t.line,
                    format!(
                        "column {}: frame {lines} has more than {channel_count} values (the skeleton has {channel_count} channels)",
                        t.col
                    ),
                ));
            }
            values.push(self.parse_number(t, "frame value")?);
            in_line += 1;
        }
        if lines > 0 && in_line != channel_count {
            return Err(self.short_frame(cur_line, lines, in_line, channel_count));
        }
        if lines != frame_count && !(channel_count == 0 && lines == 0) {
            return Err(self.err(
                self.lx.last_line,
                format!(
                    "`Frames: {frame_count}` (line {frames_line}) but the file has {lines} frame lines ({} of {} values)",
                    values.len(),
                    total
                ),
            ));
        }
        Ok(BvhMotion {
            frame_time,
            frame_count,
            channel_count,
            values,
        })
    }

    fn short_frame(&self, line: usize, frame: usize, found: usize, channels: usize) -> BvhError {
        self.err(
            line,
            format!("frame {frame} has {found} values, expected {channels} (one per channel)"),
        )
    }
}
