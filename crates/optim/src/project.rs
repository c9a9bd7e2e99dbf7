//! The project file `*.sinew.json`: everything a repair or an optimization needs, as data.
//!
//! A project names its model (`"default"` for the shipped 17-segment body, or a path to an
//! `.osim` or Sinew `.json` model, relative to the project file's directory), the strength edits
//! (a list of `{target, scale}` applied in order — a muscle or muscle-group name and a factor on
//! F0, 0 = removed; factors multiply, so a muscle in two scaled groups gets both), the motion's
//! degrees of freedom by coordinate name, the user's keyframes (u and a value per DOF name), the
//! contact schedule, optionally where the supporting feet are planted, the spline state x
//! (control points per DOF name and t_f), the solver settings and, once a command has run, its
//! report. Floats round-trip bit for bit (serde_json's `float_roundtrip`).
//!
//! Optionally, `reference`: a dense reference trajectory θ_u for the closeness objective (paper
//! eq 36), the user's motion at its own frames (`times` in seconds, increasing from 0, and per
//! DOF name a value at each time), as `sinew import` writes it for captured motions. Projects
//! without it (sketched ones, and files written before it existed) load as before.
//!
//! Optionally, `at_rest`: `{"start": bool, "end": bool}`, the motion starts and/or ends with
//! every DOF at rest ([`AtRest`]); the keyframe fit and both solvers keep it. Absent: neither.
//!
//! Optionally, `solver.joint_limits`: `"anatomical"` bounds the control points by the model's
//! ranges narrowed to a healthy adult's range of motion ([`JointLimits`]); absent or `"model"`:
//! by the model's coordinate ranges.
//!
//! [`Project::load`] never panics: malformed JSON, a foreign file, unknown fields, unknown DOF
//! or muscle names, wrong lengths, non-finite values and missing model files are
//! [`ProjectError`]s naming the file, the line (and column where serde_json knows it) and the
//! field.
//!
//! Planted feet: a [`FeasibilityProblem`] plants each support phase's feet where its initial
//! motion has them at the phase start. Re-deriving them from a repaired motion would move them
//! a little (and change K), so a command that writes a result stores the planted feet it used in
//! `planted`; a project without them (a fresh sketch) derives them from its spline.

use std::fmt;
use std::marker::PhantomData;
use std::path::{Path, PathBuf};

use glam::DVec3;
use serde::de::{self, MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use sinew_core::Model;
use sinew_core::atomic_write::write_atomic;
use sinew_core::default_model::default_model;
use sinew_core::osim::load_osim;
use sinew_muscle::edits::MuscleEdits;

use crate::at_rest::AtRest;
use crate::bspline::CubicBasis;
use crate::contact::ContactSchedule;
use crate::feasibility::FeasibilityProblem;
use crate::gait::{gait_dofs, gait_keyframes, gait_motion, gait_planted, gait_schedule};
use crate::joint_limits::JointLimits;
use crate::kick::{KICK_AT_REST, kick_dofs, kick_keyframes, kick_motion, kick_schedule};
use crate::motion::{Keyframe, SplineMotion};
use crate::repair::{DEFAULT_EPSILON, RepairResult, RepairSettings};
use crate::sample::{BodySetup, PLANTED_TOLERANCE, PlantedFeet};
use crate::standup::{standup_dofs, standup_keyframes, standup_motion, standup_schedule};

/// The `format` tag every project file carries.
pub const PROJECT_FORMAT: &str = "sinew-project";
/// The newest `format_version` this build reads (and the one it writes).
pub const PROJECT_FORMAT_VERSION: u32 = 1;
/// The model reference meaning the shipped default model.
pub const DEFAULT_MODEL_REF: &str = "default";
/// Default n_s.
pub const DEFAULT_SAMPLES: usize = 50;
/// Default SQP iteration limit.
pub const DEFAULT_MAX_ITERATIONS: u64 = 200;
/// Default t_f range (s).
pub const DEFAULT_T_F_RANGE: [f64; 2] = [0.3, 3.0];
/// n_s of the shipped kick: 19 rather than 50, so that `sinew repair` on it takes seconds (the
/// cost of an SQP iteration grows with n_s); 19 samples over 1 s are 56 ms apart, finer than the
/// kick's fastest joint motion. 19 and not 20: with 6 control points the cubic B-spline has
/// 3 spans, and n_s − 1 = 18 puts a sample on each inner knot (u = 1/3, 2/3). q̈ is piecewise
/// linear with its kinks at the knots, so that is where the ZMP and the torques peak between
/// samples: with 20 samples the knot at 1/3 fell between two, and the repaired kick's ZMP left
/// the sole there (K ≈ 20 at 2× and 4× denser sampling, all 20 samples ≤ ε); with 19 the
/// repaired kick stays ≤ ε at 2× and 4× denser samples too. Any project's n_s is rounded up
/// the same way ([`Project::sample_count`]).
pub const KICK_SAMPLES: usize = 19;
/// n_s of the shipped stand-up: 19 samples 83 ms apart over its 1.5 s, for a repair of seconds,
/// on the knots of its 3-span splines (as [`KICK_SAMPLES`]).
pub const STANDUP_SAMPLES: usize = 19;
/// n_s of the shipped gait: 21 samples 32 ms apart over its 0.63 s half cycle, on the knots of
/// its 5-span splines (8 control points).
pub const GAIT_SAMPLES: usize = 21;
/// Relative slack on `solver.t_f_range` when checking `spline.t_f`.
const T_F_TOLERANCE: f64 = 1e-9;
/// The largest n_s a project may ask for.
pub const MAX_SAMPLES: usize = 100_000;

/// Values keyed by DOF name, kept in file order (a JSON object; a name may appear once).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ByDof<T>(pub Vec<(String, T)>);

impl<T> ByDof<T> {
    /// The value of the named DOF.
    pub fn get(&self, name: &str) -> Option<&T> {
        self.0.iter().find(|(n, _)| n == name).map(|(_, v)| v)
    }
}

impl<T: Serialize> Serialize for ByDof<T> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(self.0.len()))?;
        for (k, v) in &self.0 {
            map.serialize_entry(k, v)?;
        }
        map.end()
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for ByDof<T> {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct ByDofVisitor<T>(PhantomData<T>);
        impl<'de, T: Deserialize<'de>> Visitor<'de> for ByDofVisitor<T> {
            type Value = ByDof<T>;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an object of values by DOF name")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut access: A) -> Result<Self::Value, A::Error> {
                let mut out: Vec<(String, T)> = Vec::new();
                while let Some(key) = access.next_key::<String>()? {
                    if out.iter().any(|(n, _)| *n == key) {
                        return Err(de::Error::custom(format!("DOF '{key}' appears twice")));
                    }
                    let value = access.next_value()?;
                    out.push((key, value));
                }
                Ok(ByDof(out))
            }
        }
        deserializer.deserialize_map(ByDofVisitor(PhantomData))
    }
}

/// One strength edit: F0 of the target muscle (or of every muscle of the target group) is
/// multiplied by `scale`; 0 removes it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MuscleEditSpec {
    /// A muscle name, or else a muscle-group name, of the model.
    pub target: String,
    /// Factor on F0 (finite, ≥ 0).
    pub scale: f64,
}

/// A keyframe: a posture at normalized time u.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProjectKeyframe {
    /// Normalized time in [0, 1].
    pub u: f64,
    /// A value for every DOF of the project.
    pub values: ByDof<f64>,
}

/// The spline state x: control points per DOF and t_f (paper eq 25).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SplineState {
    /// Control points per DOF (≥ 4).
    pub control_points: usize,
    /// End time (s).
    pub t_f: f64,
    /// `control_points` values for every DOF of the project.
    pub control: ByDof<Vec<f64>>,
}

/// Where one support phase's feet are planted: ground positions of each sole's vertices (m).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantedSpec {
    /// Left sole vertices.
    pub left: Vec<[f64; 3]>,
    /// Right sole vertices.
    pub right: Vec<[f64; 3]>,
}

/// A dense reference trajectory θ_u (see the module doc).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceTrajectory {
    /// Frame times (s): at least 2, increasing, the first 0.
    pub times: Vec<f64>,
    /// For every DOF of the project, its value at each time.
    pub values: ByDof<Vec<f64>>,
}

/// Solver settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SolverSettings {
    /// n_s, the samples K is evaluated at (≥ 2).
    pub n_samples: usize,
    /// ε (N²·m²): the largest max K accepted as feasible.
    pub epsilon: f64,
    /// SQP iteration limit.
    pub max_iterations: u64,
    /// Bounds on t_f (s).
    pub t_f_range: [f64; 2],
    /// How far (m) each coordinate of a planted sole vertex may drift from its planted place
    /// before K counts the drift ([`PLANTED_TOLERANCE`]; written only when it differs).
    #[serde(skip_serializing_if = "is_default_planted_tolerance")]
    pub planted_tolerance: f64,
    /// Which joint limits bound the control points: `"model"` (the model's coordinate ranges,
    /// the default, not written) or `"anatomical"` ([`JointLimits`]).
    #[serde(skip_serializing_if = "JointLimits::is_model")]
    pub joint_limits: JointLimits,
}

fn is_default_planted_tolerance(t: &f64) -> bool {
    *t == PLANTED_TOLERANCE
}

/// The largest `solver.planted_tolerance` accepted (m).
pub const MAX_PLANTED_TOLERANCE: f64 = 0.05;

impl Default for SolverSettings {
    fn default() -> Self {
        Self {
            n_samples: DEFAULT_SAMPLES,
            epsilon: DEFAULT_EPSILON,
            max_iterations: DEFAULT_MAX_ITERATIONS,
            t_f_range: DEFAULT_T_F_RANGE,
            planted_tolerance: PLANTED_TOLERANCE,
            joint_limits: JointLimits::Model,
        }
    }
}

/// The report of a repair or an optimization: also the `--report` file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunReport {
    /// The command: `"repair"` or `"optimize"`.
    pub command: String,
    /// The objective optimized (`None`, written as null, for a repair).
    pub objective: Option<String>,
    /// J of the optimization's start motion (`sinew optimize`; absent for a repair).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_objective: Option<f64>,
    /// J of the result (`sinew optimize`; absent for a repair).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub final_objective: Option<f64>,
    /// Iterations of the feasibility repair `sinew optimize` ran first, when the input motion
    /// was not feasible (absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub repair_iterations: Option<u64>,
    /// Whether max K ≤ ε at the end.
    pub feasible: bool,
    /// max K of the input motion (N²·m²).
    pub initial_max_k: f64,
    /// max K of the result (N²·m²).
    pub final_max_k: f64,
    /// ε (N²·m²).
    pub epsilon: f64,
    /// SQP iterations.
    pub iterations: u64,
    /// Why the solver stopped.
    pub termination: String,
    /// Wall time of the solve (s).
    pub wall_seconds: f64,
    /// t_f of the result (s).
    pub t_f: f64,
    /// n_s.
    pub n_samples: usize,
    /// K at every sample of the result (N²·m²).
    pub per_sample_k: Vec<f64>,
}

impl RunReport {
    /// The report of a repair.
    pub fn from_repair(result: &RepairResult) -> Self {
        Self {
            command: "repair".into(),
            objective: None,
            initial_objective: None,
            final_objective: None,
            repair_iterations: None,
            feasible: result.feasible,
            initial_max_k: result.initial_max_k,
            final_max_k: result.final_max_k,
            epsilon: result.epsilon,
            iterations: result.iterations,
            termination: result.termination.clone(),
            wall_seconds: result.wall_seconds,
            t_f: result.motion.t_f,
            n_samples: result.per_sample_k.len(),
            per_sample_k: result.per_sample_k.clone(),
        }
    }

    /// Pretty JSON (ends with a newline); an error if a value is not finite (JSON has no NaN).
    pub fn to_json_string(&self) -> Result<String, String> {
        let finite = [
            self.initial_max_k,
            self.final_max_k,
            self.epsilon,
            self.wall_seconds,
            self.t_f,
        ]
        .iter()
        .chain(&self.per_sample_k)
        .chain(self.initial_objective.iter())
        .chain(self.final_objective.iter())
        .all(|v| v.is_finite());
        if !finite {
            return Err("the report has a non-finite value".into());
        }
        let mut s = serde_json::to_string_pretty(self).map_err(|e| e.to_string())?;
        s.push('\n');
        Ok(s)
    }
}

/// A Sinew project (see the module doc).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Project {
    /// Always [`PROJECT_FORMAT`].
    pub format: String,
    /// File format version (1 ≤ v ≤ [`PROJECT_FORMAT_VERSION`]).
    pub format_version: u32,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// `"default"`, or a path to an `.osim`/`.json` model relative to the project's directory.
    pub model: String,
    /// Strength edits, applied in order.
    #[serde(default)]
    pub muscle_edits: Vec<MuscleEditSpec>,
    /// The motion's degrees of freedom (model coordinate names); other coordinates keep their
    /// defaults.
    pub dofs: Vec<String>,
    /// The user's keyframes.
    pub keyframes: Vec<ProjectKeyframe>,
    /// Which feet support the body when.
    pub contact: ContactSchedule,
    /// Where each support phase's feet are planted (one entry per contact phase); derived from
    /// the spline when absent.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planted: Option<Vec<PlantedSpec>>,
    /// The spline state x.
    pub spline: SplineState,
    /// Which ends of the motion are at rest (every DOF's velocity zero): kept by the keyframe
    /// fit and by both solvers ([`AtRest`]). Absent: neither.
    #[serde(default, skip_serializing_if = "AtRest::is_free")]
    pub at_rest: AtRest,
    /// A dense reference trajectory for the closeness objective, when the motion was captured.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub reference: Option<ReferenceTrajectory>,
    /// Solver settings.
    #[serde(default)]
    pub solver: SolverSettings,
    /// The last command's report.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub results: Option<RunReport>,
}

/// What is wrong with a project file: one line, `FILE:LINE:COLUMN: field FIELD: MESSAGE` (the
/// parts that are not known are left out).
#[derive(Clone, Debug, PartialEq)]
pub struct ProjectError {
    /// The file (or other source).
    pub source: String,
    /// 1-based line, when known.
    pub line: Option<usize>,
    /// 1-based column, when known.
    pub column: Option<usize>,
    /// The field, as a path (`keyframes[1].values.knee_angle_r`), when known.
    pub field: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for ProjectError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.source)?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
            if let Some(c) = self.column {
                write!(f, ":{c}")?;
            }
        }
        f.write_str(": ")?;
        if let Some(field) = &self.field {
            write!(f, "field `{field}`: ")?;
        }
        // One line, always.
        f.write_str(&self.message.replace(['\n', '\r'], " "))
    }
}

impl std::error::Error for ProjectError {}

/// A problem found by the checks: the field path and the message.
pub type Invalid = (String, String);

fn invalid(field: impl Into<String>, message: impl Into<String>) -> Invalid {
    (field.into(), message.into())
}

/// The 1-based line of a field path in `text`: each named segment (a `"key"`) is looked for
/// after the previous one, and `[k]` moves to the start of element k of the array that follows.
/// Exact for files laid out as Sinew writes them; `None` when a segment is not found.
fn locate(text: &str, field: &str) -> Option<usize> {
    let mut pos = 0usize;
    let mut found_any = false;
    for part in field.split('.') {
        let (name, index) = match part.find('[') {
            Some(i) => (&part[..i], part[i + 1..].trim_end_matches(']').parse::<usize>().ok()),
            None => (part, None),
        };
        if !name.is_empty() {
            let needle = format!("\"{name}\"");
            pos += text.get(pos..)?.find(&needle)? + needle.len();
            found_any = true;
        }
        if let Some(k) = index {
            pos = array_element(text, pos, k)?;
        }
    }
    found_any.then(|| text[..pos].matches('\n').count() + 1)
}

/// Byte position of element `k` of the first JSON array starting at or after `from`.
fn array_element(text: &str, from: usize, k: usize) -> Option<usize> {
    let bytes = text.as_bytes();
    let mut i = from + text.get(from..)?.find('[')? + 1;
    let (mut depth, mut commas, mut in_string, mut escaped) = (0usize, 0usize, false, false);
    while let Some(&b) = bytes.get(i) {
        if !in_string && depth == 0 && commas == k && !b.is_ascii_whitespace() && b != b',' {
            return (b != b']').then_some(i);
        }
        if in_string {
            match (escaped, b) {
                (true, _) => escaped = false,
                (false, b'\\') => escaped = true,
                (false, b'"') => in_string = false,
                _ => {}
            }
        } else {
            match b {
                b'"' => in_string = true,
                b'[' | b'{' => depth += 1,
                b']' | b'}' if depth == 0 => return None,
                b']' | b'}' => depth -= 1,
                b',' if depth == 0 => commas += 1,
                _ => {}
            }
        }
        i += 1;
    }
    None
}

/// serde_json's message without its " at line L column C" suffix.
fn bare_message(e: &serde_json::Error) -> String {
    let s = e.to_string();
    let suffix = format!(" at line {} column {}", e.line(), e.column());
    s.strip_suffix(&suffix).map(str::to_string).unwrap_or(s)
}

fn check_finite(field: &str, values: &[f64]) -> Result<(), Invalid> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(invalid(field, format!("value {i} is not a finite number"))),
        None => Ok(()),
    }
}

/// Looks a DOF name up in `by`, checking that `by` names exactly the project's DOFs.
fn in_dof_order<'a, T>(field: &str, dofs: &[String], by: &'a ByDof<T>) -> Result<Vec<&'a T>, Invalid> {
    if let Some((name, _)) = by.0.iter().find(|(n, _)| !dofs.contains(n)) {
        return Err(invalid(
            format!("{field}.{name}"),
            format!("'{name}' is not one of the project's dofs"),
        ));
    }
    dofs.iter()
        .map(|d| {
            by.get(d)
                .ok_or_else(|| invalid(field, format!("no value for DOF '{d}'")))
        })
        .collect()
}

impl Project {
    /// A project for `motion` (DOFs = model coordinates `dofs`) sketched from `keyframes`, with
    /// default solver settings, no edits and no results.
    pub fn new(
        model_ref: &str,
        model: &Model,
        dofs: &[usize],
        keyframes: &[Keyframe],
        contact: ContactSchedule,
        motion: &SplineMotion,
    ) -> Result<Self, String> {
        let names = dofs
            .iter()
            .map(|&c| {
                model
                    .coordinates
                    .get(c)
                    .map(|x| x.name.clone())
                    .ok_or_else(|| format!("coordinate index {c} is out of range"))
            })
            .collect::<Result<Vec<String>, String>>()?;
        if motion.dofs != names.len() || motion.control.len() != names.len() * motion.control_points {
            return Err(format!(
                "the motion has {} DOFs, {} are named",
                motion.dofs,
                names.len()
            ));
        }
        let keyframes = keyframes
            .iter()
            .map(|k| {
                if k.pose.len() != names.len() {
                    return Err(format!(
                        "a keyframe has {} values for {} DOFs",
                        k.pose.len(),
                        names.len()
                    ));
                }
                Ok(ProjectKeyframe {
                    u: k.u,
                    values: ByDof(names.iter().cloned().zip(k.pose.iter().copied()).collect()),
                })
            })
            .collect::<Result<Vec<_>, String>>()?;
        let mut project = Self {
            format: PROJECT_FORMAT.into(),
            format_version: PROJECT_FORMAT_VERSION,
            description: String::new(),
            model: model_ref.into(),
            muscle_edits: Vec::new(),
            dofs: names,
            keyframes,
            contact,
            planted: None,
            spline: SplineState {
                control_points: motion.control_points,
                t_f: motion.t_f,
                control: ByDof(Vec::new()),
            },
            at_rest: AtRest::default(),
            reference: None,
            solver: SolverSettings::default(),
            results: None,
        };
        project.set_motion(motion)?;
        Ok(project)
    }

    /// The paper's kick (§9.1, Fig. 7) on the default model: see [`crate::kick`].
    pub fn kick() -> Result<Self, String> {
        let model = default_model();
        let mut project = Self::new(
            DEFAULT_MODEL_REF,
            &model,
            &kick_dofs(&model),
            &kick_keyframes(&model)?,
            kick_schedule(),
            &kick_motion(&model)?,
        )?;
        project.description = "The kick of Komura et al. (2000), §9.1, Fig. 7: two keyframes standing on the left \
                               foot; the final posture has the right hip flexed 85° with the knee fully extended. \
                               6 control points per DOF, t_f = 1 s; the body starts at rest."
            .into();
        project.at_rest = KICK_AT_REST;
        project.solver.n_samples = KICK_SAMPLES;
        Ok(project)
    }

    /// The paper's standing-up motion (§9.2, Fig. 10) on the default model: see
    /// [`crate::standup`].
    pub fn standup() -> Result<Self, String> {
        let model = default_model();
        let mut project = Self::new(
            DEFAULT_MODEL_REF,
            &model,
            &standup_dofs(&model),
            &standup_keyframes(&model)?,
            standup_schedule(),
            &standup_motion(&model)?,
        )?;
        project.description = "The standing-up motion of Komura et al. (2000), §9.2, Fig. 10: two keyframes, from a \
                               crouch (knees flexed 80°, ankles dorsiflexed 25°, trunk leaning forward over the feet) \
                               to standing, both feet planted throughout. 6 control points per DOF, t_f = 1.5 s."
            .into();
        project.solver.n_samples = STANDUP_SAMPLES;
        Ok(project)
    }

    /// The paper's gait (§9.3, Fig. 11) on the default model: a half cycle from OpenSim's
    /// subject01 walking trial, see [`crate::gait`].
    pub fn gait() -> Result<Self, String> {
        let model = default_model();
        let mut project = Self::new(
            DEFAULT_MODEL_REF,
            &model,
            &gait_dofs(&model),
            &gait_keyframes(&model)?,
            gait_schedule(),
            &gait_motion(&model)?,
        )?;
        project.description = "The gait of Komura et al. (2000), §9.3, Fig. 11: four keyframes of a half cycle \
                               (OpenSim subject01_walk1_ik.mot at 0.700, 0.917, 1.117 and 1.333 s; CC BY 3.0, the \
                               OpenSim project): double support, the right foot alone, double support, the right \
                               foot planted at one place throughout. 8 control points per DOF, t_f = the recorded \
                               0.633 s."
            .into();
        project.set_planted(&gait_planted(&model)?);
        project.solver.n_samples = GAIT_SAMPLES;
        Ok(project)
    }

    /// Parses and checks a project (everything that needs no model). `source` names it in errors.
    pub fn from_json_str(text: &str, source: &str) -> Result<Self, ProjectError> {
        let err = |line: Option<usize>, column: Option<usize>, field: Option<String>, message: String| ProjectError {
            source: source.to_string(),
            line,
            column,
            field,
            message,
        };
        // First as plain JSON: syntax errors, and files that are not projects at all.
        let value: serde_json::Value = serde_json::from_str(text).map_err(|e| {
            err(
                Some(e.line()),
                Some(e.column()),
                None,
                format!("not valid JSON: {}", bare_message(&e)),
            )
        })?;
        let tag = value.get("format").and_then(|v| v.as_str());
        if tag != Some(PROJECT_FORMAT) {
            let what = if value.get("bodies").is_some() && value.get("muscles").is_some() {
                " (it looks like a Sinew model: pass it as the project's \"model\")"
            } else {
                ""
            };
            return Err(err(
                if tag.is_some() { locate(text, "format") } else { Some(1) },
                None,
                Some("format".into()),
                format!("not a Sinew project: expected \"format\": \"{PROJECT_FORMAT}\"{what}"),
            ));
        }
        match value.get("format_version").and_then(|v| v.as_u64()) {
            Some(v) if v > u64::from(PROJECT_FORMAT_VERSION) => {
                return Err(err(
                    locate(text, "format_version"),
                    None,
                    Some("format_version".into()),
                    format!(
                        "written by a newer Sinew (format_version {v}; this build reads up to {PROJECT_FORMAT_VERSION})"
                    ),
                ));
            }
            _ => {}
        }
        let mut de = serde_json::Deserializer::from_str(text);
        let project: Project = serde_path_to_error::deserialize(&mut de).map_err(|e| {
            let path = e.path().to_string();
            let inner = e.inner();
            err(
                Some(inner.line()),
                Some(inner.column()),
                (path != "." && !path.is_empty()).then_some(path),
                bare_message(inner),
            )
        })?;
        project
            .check()
            .map_err(|(field, message)| err(locate(text, &field), None, Some(field), message))?;
        Ok(project)
    }

    /// Reads, parses and checks the project at `path`, and resolves its model (relative to
    /// `path`'s directory); returns both.
    pub fn load_with_model(path: &Path) -> Result<(Self, Model), ProjectError> {
        let source = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| ProjectError {
            source: source.clone(),
            line: None,
            column: None,
            field: None,
            message: format!("cannot read: {e}"),
        })?;
        let project = Self::from_json_str(&text, &source)?;
        let at = |(field, message): Invalid| ProjectError {
            source: source.clone(),
            line: locate(&text, &field),
            column: None,
            field: Some(field),
            message,
        };
        let model = project
            .resolve_model(&base_dir(path))
            .map_err(|m| at(invalid("model", m)))?;
        project.check_model(&model).map_err(at)?;
        Ok((project, model))
    }

    /// Reads, parses and checks the project at `path` (its model included).
    pub fn load(path: &Path) -> Result<Self, ProjectError> {
        Self::load_with_model(path).map(|(p, _)| p)
    }

    /// Pretty JSON, ending with a newline (what [`Project::save`] writes).
    pub fn to_json_string(&self) -> Result<String, String> {
        self.check().map_err(|(f, m)| format!("field `{f}`: {m}"))?;
        let mut s = serde_json::to_string_pretty(self).map_err(|e| e.to_string())?;
        s.push('\n');
        Ok(s)
    }

    /// Checks and writes the project to `path` atomically.
    pub fn save(&self, path: &Path) -> Result<(), String> {
        let text = self
            .to_json_string()
            .map_err(|e| format!("{}: not saved: {e}", path.display()))?;
        write_atomic(path, text.as_bytes()).map_err(|e| format!("{}: cannot write: {e}", path.display()))
    }

    /// The checks that need no model.
    pub fn check(&self) -> Result<(), Invalid> {
        if self.format != PROJECT_FORMAT {
            return Err(invalid("format", format!("must be \"{PROJECT_FORMAT}\"")));
        }
        if self.format_version == 0 || self.format_version > PROJECT_FORMAT_VERSION {
            return Err(invalid(
                "format_version",
                format!(
                    "{} is not a version this build reads (1 to {PROJECT_FORMAT_VERSION})",
                    self.format_version
                ),
            ));
        }
        if self.model.trim().is_empty() {
            return Err(invalid("model", "empty: use \"default\" or a model file path"));
        }
        for (i, e) in self.muscle_edits.iter().enumerate() {
            if e.target.is_empty() {
                return Err(invalid(format!("muscle_edits[{i}].target"), "empty"));
            }
            if !(e.scale.is_finite() && e.scale >= 0.0) {
                return Err(invalid(
                    format!("muscle_edits[{i}].scale"),
                    format!("{} must be a finite number ≥ 0", e.scale),
                ));
            }
        }
        if self.dofs.is_empty() {
            return Err(invalid("dofs", "the motion needs at least one DOF"));
        }
        for (i, d) in self.dofs.iter().enumerate() {
            if d.is_empty() {
                return Err(invalid(format!("dofs[{i}]"), "empty name"));
            }
            if self.dofs[..i].contains(d) {
                return Err(invalid(format!("dofs[{i}]"), format!("'{d}' is listed twice")));
            }
        }
        let m = self.spline.control_points;
        CubicBasis::new(m).map_err(|e| invalid("spline.control_points", e))?;
        if self.keyframes.is_empty() {
            return Err(invalid("keyframes", "the motion needs at least one keyframe"));
        }
        if self.keyframes.len() > m {
            return Err(invalid(
                "keyframes",
                format!("{} keyframes but only {m} control points per DOF", self.keyframes.len()),
            ));
        }
        self.at_rest
            .check_room(self.keyframes.len(), m)
            .map_err(|e| invalid("at_rest", e))?;
        for (k, kf) in self.keyframes.iter().enumerate() {
            let field = format!("keyframes[{k}]");
            if !(kf.u.is_finite() && (0.0..=1.0).contains(&kf.u)) {
                return Err(invalid(format!("{field}.u"), format!("{} is outside [0, 1]", kf.u)));
            }
            if self.keyframes[..k].iter().any(|o| (o.u - kf.u).abs() < 1e-9) {
                return Err(invalid(format!("{field}.u"), format!("two keyframes at u = {}", kf.u)));
            }
            let values = in_dof_order(&format!("{field}.values"), &self.dofs, &kf.values)?;
            for (d, v) in self.dofs.iter().zip(values) {
                if !v.is_finite() {
                    return Err(invalid(format!("{field}.values.{d}"), "not a finite number"));
                }
            }
        }
        let phase_numbers_finite = self
            .contact
            .phases
            .iter()
            .all(|p| p.start.is_finite() && p.end.is_finite());
        if !phase_numbers_finite {
            return Err(invalid("contact.phases", "a phase bound is not a finite number"));
        }
        self.contact.validate().map_err(|e| invalid("contact.phases", e))?;
        if let Some(planted) = &self.planted {
            if planted.len() != self.contact.phases.len() {
                return Err(invalid(
                    "planted",
                    format!(
                        "{} entries for {} contact phases",
                        planted.len(),
                        self.contact.phases.len()
                    ),
                ));
            }
            for (i, p) in planted.iter().enumerate() {
                let flat: Vec<f64> = p.left.iter().chain(&p.right).flatten().copied().collect();
                check_finite(&format!("planted[{i}]"), &flat)?;
            }
        }
        let t_f = self.spline.t_f;
        if !(t_f.is_finite() && t_f > 0.0) {
            return Err(invalid(
                "spline.t_f",
                format!("{t_f} must be a positive number of seconds"),
            ));
        }
        let control = in_dof_order("spline.control", &self.dofs, &self.spline.control)?;
        for (d, c) in self.dofs.iter().zip(control) {
            let field = format!("spline.control.{d}");
            if c.len() != m {
                return Err(invalid(
                    field,
                    format!("{} control points, spline.control_points is {m}", c.len()),
                ));
            }
            check_finite(&field, c)?;
        }
        if let Some(r) = &self.reference {
            check_finite("reference.times", &r.times)?;
            if r.times.len() < 2 || r.times[0] != 0.0 || r.times.windows(2).any(|w| w[1] <= w[0]) {
                return Err(invalid("reference.times", "needs at least 2 times, increasing from 0"));
            }
            let values = in_dof_order("reference.values", &self.dofs, &r.values)?;
            for (d, v) in self.dofs.iter().zip(values) {
                let field = format!("reference.values.{d}");
                if v.len() != r.times.len() {
                    return Err(invalid(
                        field,
                        format!("{} values for {} times", v.len(), r.times.len()),
                    ));
                }
                check_finite(&field, v)?;
            }
        }
        let s = &self.solver;
        if !(2..=MAX_SAMPLES).contains(&s.n_samples) {
            return Err(invalid(
                "solver.n_samples",
                format!("{} is not between 2 and {MAX_SAMPLES}", s.n_samples),
            ));
        }
        if !(s.epsilon.is_finite() && s.epsilon > 0.0) {
            return Err(invalid(
                "solver.epsilon",
                format!("{} must be a positive number", s.epsilon),
            ));
        }
        if s.max_iterations == 0 {
            return Err(invalid("solver.max_iterations", "must be at least 1"));
        }
        if !(0.0..=MAX_PLANTED_TOLERANCE).contains(&s.planted_tolerance) {
            return Err(invalid(
                "solver.planted_tolerance",
                format!(
                    "{} m is not a length between 0 and {MAX_PLANTED_TOLERANCE} m",
                    s.planted_tolerance
                ),
            ));
        }
        let [lo, hi] = s.t_f_range;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && lo <= hi) {
            return Err(invalid(
                "solver.t_f_range",
                format!("[{lo}, {hi}] is not a positive interval"),
            ));
        }
        // The solver may leave a bound by rounding (~1e-11 s): accept 1e-9 relative.
        if !(lo * (1.0 - T_F_TOLERANCE)..=hi * (1.0 + T_F_TOLERANCE)).contains(&t_f) {
            return Err(invalid(
                "spline.t_f",
                format!("{t_f} s is outside solver.t_f_range [{lo}, {hi}]"),
            ));
        }
        if let Some(r) = &self.results {
            let finite = [r.initial_max_k, r.final_max_k, r.epsilon, r.wall_seconds, r.t_f]
                .iter()
                .chain(&r.per_sample_k)
                .chain(r.initial_objective.iter())
                .chain(r.final_objective.iter())
                .all(|v| v.is_finite());
            if !finite {
                return Err(invalid("results", "a value is not a finite number"));
            }
        }
        Ok(())
    }

    /// The model the project names, `base_dir` being the project file's directory.
    pub fn resolve_model(&self, base_dir: &Path) -> Result<Model, String> {
        if self.model == DEFAULT_MODEL_REF {
            return Ok(default_model());
        }
        let path = base_dir.join(&self.model);
        if !path.is_file() {
            return Err(format!("model file {} not found", path.display()));
        }
        let ext = path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("osim") | Some("xml") => load_osim(&path).map_err(|e| e.to_string()),
            Some("json") => {
                let text =
                    std::fs::read_to_string(&path).map_err(|e| format!("{}: cannot read: {e}", path.display()))?;
                Model::from_json_str(&text, &path.display().to_string()).map_err(|e| e.to_string())
            }
            _ => Err(format!(
                "{}: unknown model format (expected \"default\", an OpenSim .osim or a Sinew model .json)",
                path.display()
            )),
        }
    }

    /// The checks against the model: DOF names are independent coordinates, edit targets exist,
    /// planted feet have the soles' vertex counts.
    pub fn check_model(&self, model: &Model) -> Result<(), Invalid> {
        self.dof_indices(model)?;
        self.muscle_edits(model)?;
        if let Some(planted) = &self.planted {
            let setup_soles = sole_indices(model).map_err(|e| invalid("planted", e))?;
            for (i, p) in planted.iter().enumerate() {
                let (nl, nr) = (
                    model.soles[setup_soles.0].polygon.len(),
                    model.soles[setup_soles.1].polygon.len(),
                );
                if p.left.len() != nl || p.right.len() != nr {
                    return Err(invalid(
                        format!("planted[{i}]"),
                        format!(
                            "{}/{} sole vertices, the model's soles have {nl}/{nr}",
                            p.left.len(),
                            p.right.len()
                        ),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Model coordinate indices of the DOFs.
    pub fn dof_indices(&self, model: &Model) -> Result<Vec<usize>, Invalid> {
        self.dofs
            .iter()
            .enumerate()
            .map(|(i, name)| {
                let c = model
                    .coordinate_index(name)
                    .ok_or_else(|| invalid(format!("dofs[{i}]"), format!("the model has no coordinate '{name}'")))?;
                if model.is_dependent(c) {
                    return Err(invalid(
                        format!("dofs[{i}]"),
                        format!("'{name}' is set by a coupler, not a degree of freedom"),
                    ));
                }
                Ok(c)
            })
            .collect()
    }

    /// The strength edits for `model`.
    pub fn muscle_edits(&self, model: &Model) -> Result<MuscleEdits, Invalid> {
        let mut edits = MuscleEdits::for_model(model);
        for (i, e) in self.muscle_edits.iter().enumerate() {
            let applied = if model.muscle_index(&e.target).is_some() {
                edits.scale_muscle(model, &e.target, e.scale)
            } else if model.group(&e.target).is_some() {
                edits.scale_group(model, &e.target, e.scale)
            } else {
                return Err(invalid(
                    format!("muscle_edits[{i}].target"),
                    format!("the model has no muscle or muscle group '{}'", e.target),
                ));
            };
            applied.map_err(|err| invalid(format!("muscle_edits[{i}]"), err.0))?;
        }
        Ok(edits)
    }

    /// θ_u of the closeness objective (eqs 36–37): the user's motion, not the current spline
    /// (which may be an earlier repair's or optimization's output). The dense `reference`
    /// trajectory when the project has one (a captured motion), as its least-squares spline with
    /// the project's control points and t_f (times normalized by the reference's last); else the
    /// smoothest spline through the keyframes ([`SplineMotion::from_keyframes`]), the motion the
    /// user sketched. Used by `sinew optimize`, `sinew fatigue` and the desktop app.
    pub fn closeness_reference(&self) -> Result<SplineMotion, String> {
        match &self.reference {
            Some(r) => {
                let last = r.times.last().copied().unwrap_or(0.0);
                if !(last.is_finite() && last > 0.0) {
                    return Err("closeness: the reference trajectory's last time must be positive".into());
                }
                let u: Vec<f64> = r.times.iter().map(|t| t / last).collect();
                let columns = self
                    .dofs
                    .iter()
                    .map(|d| {
                        r.values
                            .get(d)
                            .cloned()
                            .ok_or_else(|| format!("closeness: the reference has no values for DOF '{d}'"))
                    })
                    .collect::<Result<Vec<_>, String>>()?;
                crate::spline_fit::fit_samples(&u, &columns, self.spline.control_points, self.spline.t_f)
                    .map_err(|e| format!("closeness: the reference trajectory: {e}"))
            }
            None => SplineMotion::from_keyframes_at_rest(
                &self.keyframe_poses()?,
                self.spline.control_points,
                self.spline.t_f,
                self.at_rest,
            )
            .map_err(|e| format!("closeness: the keyframe-fitted motion: {e}")),
        }
    }

    /// The keyframes in DOF order.
    pub fn keyframe_poses(&self) -> Result<Vec<Keyframe>, String> {
        self.keyframes
            .iter()
            .enumerate()
            .map(|(k, kf)| {
                let values = in_dof_order(&format!("keyframes[{k}].values"), &self.dofs, &kf.values)
                    .map_err(|(f, m)| format!("{f}: {m}"))?;
                Ok(Keyframe {
                    u: kf.u,
                    pose: values.into_iter().copied().collect(),
                })
            })
            .collect()
    }

    /// The spline state as a motion (DOFs in `dofs` order).
    pub fn motion(&self) -> Result<SplineMotion, String> {
        let m = self.spline.control_points;
        let columns = in_dof_order("spline.control", &self.dofs, &self.spline.control)
            .map_err(|(f, msg)| format!("{f}: {msg}"))?;
        let mut control = Vec::with_capacity(self.dofs.len() * m);
        for (d, c) in self.dofs.iter().zip(columns) {
            if c.len() != m {
                return Err(format!("spline.control.{d}: {} control points, expected {m}", c.len()));
            }
            control.extend_from_slice(c);
        }
        Ok(SplineMotion {
            control_points: m,
            dofs: self.dofs.len(),
            control,
            t_f: self.spline.t_f,
        })
    }

    /// Stores `motion` (shaped as this project's DOFs) as the spline state.
    pub fn set_motion(&mut self, motion: &SplineMotion) -> Result<(), String> {
        let m = motion.control_points;
        if motion.dofs != self.dofs.len() || motion.control.len() != self.dofs.len() * m {
            return Err(format!(
                "the motion has {} DOFs, the project {}",
                motion.dofs,
                self.dofs.len()
            ));
        }
        self.spline = SplineState {
            control_points: m,
            t_f: motion.t_f,
            control: ByDof(
                self.dofs
                    .iter()
                    .enumerate()
                    .map(|(d, name)| (name.clone(), motion.control[d * m..(d + 1) * m].to_vec()))
                    .collect(),
            ),
        };
        Ok(())
    }

    /// Stores the planted feet of `problem` (so that the project reproduces that problem).
    pub fn set_planted(&mut self, planted: &[PlantedFeet]) {
        let arr = |v: &Vec<DVec3>| v.iter().map(|p| p.to_array()).collect();
        self.planted = Some(
            planted
                .iter()
                .map(|p| PlantedSpec {
                    left: arr(&p.left),
                    right: arr(&p.right),
                })
                .collect(),
        );
    }

    /// The repair settings of the solver section.
    pub fn repair_settings(&self) -> RepairSettings {
        RepairSettings {
            epsilon: self.solver.epsilon,
            max_iterations: self.solver.max_iterations,
            ..RepairSettings::default()
        }
    }

    /// The n_s K is evaluated at: `solver.n_samples` rounded up to the next count whose uniform
    /// samples include every knot of the spline ([`CubicBasis::knot_aligned_samples`]), e.g. 20
    /// → 22 with 6 control points. (The paper samples uniformly and is silent on knots; between
    /// samples that miss a knot a repaired motion's K could rise far above ε.)
    pub fn sample_count(&self) -> usize {
        CubicBasis::new(self.spline.control_points)
            .map(|b| b.knot_aligned_samples(self.solver.n_samples))
            .unwrap_or(self.solver.n_samples)
    }

    /// The feasibility problem on `model` (with the strength edits; the planted feet as stored,
    /// or where the spline has them; the `at_rest` conditions as tied control points) and the
    /// motion to start from: the spline state, put at rest where `at_rest` asks and it is not
    /// ([`AtRest::apply`], which keeps the end postures).
    pub fn to_problem(&self, model: Model) -> Result<(FeasibilityProblem, SplineMotion), String> {
        let flat = |(f, m): Invalid| format!("field `{f}`: {m}");
        self.check().map_err(flat)?;
        self.check_model(&model).map_err(flat)?;
        let dofs = self.dof_indices(&model).map_err(flat)?;
        let edits = self.muscle_edits(&model).map_err(flat)?;
        let mut motion = self.motion()?;
        self.at_rest.apply(&mut motion);
        let mut body = BodySetup::new(model, edits)?;
        body.planted_tolerance = self.solver.planted_tolerance;
        let [lo, hi] = self.solver.t_f_range;
        let mut problem =
            FeasibilityProblem::new(body, dofs, &motion, self.contact.clone(), self.sample_count(), (lo, hi))?;
        problem.ties = self.at_rest.ties(motion.dofs, motion.control_points);
        self.solver.joint_limits.apply(&mut problem);
        if let Some(planted) = &self.planted {
            let vecs = |v: &Vec<[f64; 3]>| v.iter().map(|p| DVec3::from_array(*p)).collect();
            problem.planted = planted
                .iter()
                .map(|p| PlantedFeet {
                    left: vecs(&p.left),
                    right: vecs(&p.right),
                })
                .collect();
        }
        Ok((problem, motion))
    }

    /// Rewrites a model path relative to `from_dir` so that it resolves the same from `to_dir`
    /// (relative when `to_dir` is an ancestor of the model's directory, absolute otherwise).
    pub fn rebase_model(&mut self, from_dir: &Path, to_dir: &Path) {
        if self.model == DEFAULT_MODEL_REF || Path::new(&self.model).is_absolute() {
            return;
        }
        let target = absolute(&from_dir.join(&self.model));
        let to = absolute(to_dir);
        let rebased = match target.strip_prefix(&to) {
            Ok(rel) => rel.to_path_buf(),
            Err(_) => target,
        };
        self.model = rebased.to_string_lossy().into_owned();
    }
}

fn absolute(p: &Path) -> PathBuf {
    std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf())
}

/// The directory a project file's relative paths are resolved against.
pub fn base_dir(project_path: &Path) -> PathBuf {
    match project_path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// The left and right soles, as [`BodySetup`] finds them.
fn sole_indices(model: &Model) -> Result<(usize, usize), String> {
    let sole_of = |suffix: &str| {
        model
            .soles
            .iter()
            .position(|s| model.bodies.get(s.body).is_some_and(|b| b.name.ends_with(suffix)))
    };
    match (sole_of("_l"), sole_of("_r")) {
        (Some(l), Some(r)) => Ok((l, r)),
        _ => Err("the model needs a left and a right sole (bodies ending in _l and _r)".into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locate_follows_paths_and_indices() {
        let text = "{\n \"a\": [\n  {\"v\": 1},\n  {\"v\": 2}\n ],\n \"b\": {\n  \"c\": 3\n }\n}\n";
        assert_eq!(locate(text, "a[1].v"), Some(4));
        assert_eq!(locate(text, "a[0].v"), Some(3));
        assert_eq!(locate(text, "b.c"), Some(7));
        assert_eq!(locate(text, "zz"), None);
        let list = "{\"d\": [\n \"x,[\\\"\",\n [1, 2],\n {\"a\": 1},\n 4\n]}";
        assert_eq!(locate(list, "d[0]"), Some(2));
        assert_eq!(locate(list, "d[1]"), Some(3));
        assert_eq!(locate(list, "d[2].a"), Some(4));
        assert_eq!(locate(list, "d[3]"), Some(5));
        assert_eq!(locate(list, "d[4]"), None);
    }

    #[test]
    fn by_dof_keeps_order_and_rejects_duplicates() {
        let v: ByDof<f64> = serde_json::from_str(r#"{"z": 1.0, "a": 2.0}"#).unwrap();
        assert_eq!(v.0[0].0, "z");
        assert_eq!(serde_json::to_string(&v).unwrap(), r#"{"z":1.0,"a":2.0}"#);
        assert!(serde_json::from_str::<ByDof<f64>>(r#"{"a": 1.0, "a": 2.0}"#).is_err());
    }
}
