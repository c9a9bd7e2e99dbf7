//! `sinew import`: a project from a motion file.
//!
//! **OpenSim coordinate tables** (`.mot`/`.sto`): the model's independent coordinates as DOFs, N
//! keyframes at evenly spaced times (linear interpolation between frames), the spline fitted to
//! them, t_f the motion's duration, one stance throughout; `reference`, every frame (the dense θ_u
//! of the closeness objective).
//!
//! **Skeleton motions**: BVH (`.bvh`; the synthetic T-pose first frame of the cgspeed CMU release
//! is dropped), glTF 2.0 (`.gltf`, `.glb`) and VRM (`.vrm`; its humanoid's `humanBones` are read
//! for the `vrm` table). The clip (`--clip`, the file's first by default; a BVH file has one,
//! `motion`) is read at its own frames, its skeleton mapped onto the model's segments (`--map`:
//! `auto`, a built-in table or a mapping file; see `sinew_core::skeleton_map`), and the model's
//! degrees of freedom fitted to every frame (`sinew_core::pose_fit`; `--scale` and `--up`
//! override the automatic scale and up axis). The project: the model's independent coordinates
//! as DOFs; t_f the clip's duration; `reference`, the fitted coordinates at every frame (the dense
//! θ_u of the closeness objective); N keyframes at evenly spaced times (linear interpolation
//! between fitted frames); the spline the least-squares fit of every fitted frame with
//! `--control-points` per DOF (not the spline through the keyframes: a capture's shape is in its
//! frames, and two keyframes would make a walk a straight line); one stance throughout, or with
//! `--stance auto` the phases read off the fitted frames and each contact's flat footprint as the
//! planted feet (see `crate::contact_detection`). `--from`/`--to` keep part of the clip (times
//! then start at 0).
//!
//! A skeleton that is not humanoid (the glTF sample Fox) is refused by the mapping. A file
//! without animation is an error, after its skeleton has been mapped: the VRM sample has a
//! humanoid T-pose and no clip, and a single pose is not a motion (a project needs t_f > 0).
//! Fits of more than a second report progress on stderr.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use clap::{Args, ValueEnum};
use sinew_core::Model;
use sinew_core::bvh::{BvhOptions, read_bvh};
use sinew_core::coordinate_table::AngleUnits;
use sinew_core::gltf_import::{ClipChoice, GltfImportOptions, read_gltf, vrm_human_bones};
use sinew_core::pose_fit::{FitOptions, MotionFit, fit_motion};
use sinew_core::skeleton_animation::SkeletonAnimation;
use sinew_core::skeleton_map::{MapChoice, UpAxis, map_skeleton};
use sinew_core::storage::Storage;
use sinew_optim::contact::{ContactSchedule, Stance};
use sinew_optim::motion::Keyframe;
use sinew_optim::motion_io::{ImportSettings, MAX_IMPORT_CONTROL_POINTS, project_from_storage};
use sinew_optim::project::{
    ByDof, DEFAULT_MODEL_REF, DEFAULT_SAMPLES, DEFAULT_T_F_RANGE, Project, ReferenceTrajectory, base_dir,
};

use super::Angles;
use super::at_rest_arg::AtRestArg;
use super::export::extension;
use crate::contact_detection::detect_contacts;
use crate::model_source::load_model;
use sinew_optim::spline_fit::fit_samples_at_rest;

/// The stance of the imported project's contact schedule.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum StanceArg {
    /// Left foot only.
    Left,
    /// Right foot only.
    Right,
    /// Both feet.
    Both,
    /// No foot (flight).
    None,
    /// Skeleton files: read off the fitted frames (a foot is down where its sole is low and
    /// still; see `contact_detection`).
    Auto,
}

/// A skeleton file's up axis.
#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum UpArg {
    /// +Y up.
    Y,
    /// +Z up.
    Z,
}

/// `sinew import …`
#[derive(Args, Debug)]
pub struct ImportArgs {
    /// The motion to import: OpenSim coordinates (.mot or .sto), BVH (.bvh), glTF (.gltf, .glb)
    /// or VRM (.vrm).
    pub input: PathBuf,
    /// Where to write the project (`*.sinew.json`).
    #[arg(long)]
    pub out: PathBuf,
    /// Model file (.osim or Sinew .json); the default 17-segment model if omitted.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// How to read the motion's angles (.mot/.sto only).
    #[arg(long, value_enum, default_value = "header")]
    pub angles: Angles,
    /// Number of keyframes (≥ 2), taken at evenly spaced times from the first to the last frame.
    #[arg(long, default_value_t = 2)]
    pub keyframes: usize,
    /// Control points per DOF of the fitted spline (≥ 4, ≥ --keyframes).
    #[arg(long, default_value_t = 6)]
    pub control_points: usize,
    /// Which ends of the motion are at rest, every DOF's velocity zero there: the fitted spline
    /// keeps it (the best such fit), and so do the solvers (the project's at_rest).
    #[arg(long, value_enum, default_value = "none")]
    pub at_rest: AtRestArg,
    /// Which feet support the body: throughout (the contact schedule is constant), or `auto`
    /// (skeleton files): phases read off the fitted frames.
    #[arg(long, value_enum, default_value = "both")]
    pub stance: StanceArg,
    /// Skeleton files: the clip to import (a glTF animation's name; a BVH file's one clip is
    /// `motion`); the file's first clip by default.
    #[arg(long)]
    pub clip: Option<String>,
    /// Skeleton files: how the joints map onto the model's segments: `auto` (the best built-in
    /// table), a table (`mixamo`, `vrm`, `cmu`, `cmu-3dsmax`, `sinew`) or a mapping file (JSON:
    /// {"pelvis": "Hips", "femur_r": "RightUpLeg", …, "scale": S, "up": "y"}).
    #[arg(long, default_value = "auto")]
    pub map: String,
    /// Skeleton files: the factor from the file's units to the model's metres (default: the
    /// model's leg length over the skeleton's, so the motion fits the model's body).
    #[arg(long)]
    pub scale: Option<f64>,
    /// Skeleton files: the file's up axis (default: detected from the rest pose).
    #[arg(long, value_enum)]
    pub up: Option<UpArg>,
    /// Skeleton files: import only the frames from this time on (s, in the clip's time).
    #[arg(long)]
    pub from: Option<f64>,
    /// Skeleton files: import only the frames up to this time (s, in the clip's time).
    #[arg(long)]
    pub to: Option<f64>,
}

/// The kind of motion file.
enum Kind {
    Table,
    Bvh,
    Gltf,
}

/// Runs the import: builds the project and writes it (atomically) to `--out`.
pub fn run(args: ImportArgs) -> Result<(), String> {
    let (project, summary) = import_project(&args)?;
    project.save(&args.out)?;
    eprintln!("wrote {}: {summary}", args.out.display());
    Ok(())
}

/// Imports a motion file with `sinew import`'s default options (the default model, two
/// keyframes, six control points per DOF, both feet down throughout), as for `--out out`; the
/// desktop app's import. Returns the project and what it holds, in words.
pub fn import_with_defaults(input: &Path, out: &Path) -> Result<(Project, String), String> {
    /// `sinew import`'s arguments, parsed with their defaults.
    #[derive(clap::Parser)]
    struct Defaults {
        #[command(flatten)]
        args: ImportArgs,
    }
    let parsed = <Defaults as clap::Parser>::try_parse_from([
        "import".as_ref(),
        input.as_os_str(),
        "--out".as_ref(),
        out.as_os_str(),
    ])
    .map_err(|e| format!("{}: {}", input.display(), e.kind()))?;
    import_project(&parsed.args)
}

/// Builds the project of `args` (nothing is written); returns it and what it holds, in words.
pub fn import_project(args: &ImportArgs) -> Result<(Project, String), String> {
    let input = &args.input;
    let kind = match extension(input).as_deref() {
        Some("mot") | Some("sto") => Kind::Table,
        Some("bvh") => Kind::Bvh,
        Some("gltf" | "glb" | "vrm") => Kind::Gltf,
        other => {
            return Err(format!(
                "{}: unknown motion format{}: import reads OpenSim .mot or .sto, BVH .bvh, glTF .gltf or .glb, or VRM .vrm",
                input.display(),
                other.map(|e| format!(" (.{e})")).unwrap_or_default()
            ));
        }
    };
    // The settings first, naming the option.
    if args.keyframes < 2 {
        return Err(format!(
            "--keyframes {}: at least 2 are needed (the first and last frames, at u = 0 and u = 1)",
            args.keyframes
        ));
    }
    if !(4..=MAX_IMPORT_CONTROL_POINTS).contains(&args.control_points) {
        return Err(format!(
            "--control-points {}: a cubic spline needs at least 4 (and this import fits at most {MAX_IMPORT_CONTROL_POINTS})",
            args.control_points
        ));
    }
    if args.keyframes > args.control_points {
        return Err(format!(
            "--keyframes {}: more keyframes than control points per DOF ({}); raise --control-points",
            args.keyframes, args.control_points
        ));
    }
    if let Some(s) = args.scale
        && !(s.is_finite() && s > 0.0)
    {
        return Err(format!("--scale {s}: must be a positive number"));
    }
    let stance = match args.stance {
        StanceArg::Left => Some(Stance::Left),
        StanceArg::Right => Some(Stance::Right),
        StanceArg::Both => Some(Stance::Both),
        StanceArg::None => Some(Stance::None),
        StanceArg::Auto => None,
    };
    let model_ref = match &args.model {
        Some(p) => p.to_string_lossy().into_owned(),
        None => DEFAULT_MODEL_REF.into(),
    };
    match kind {
        Kind::Table => {
            if args.clip.is_some()
                || args.map != "auto"
                || args.scale.is_some()
                || args.up.is_some()
                || args.from.is_some()
                || args.to.is_some()
            {
                return Err(format!(
                    "{}: --clip, --map, --scale, --up, --from and --to are for skeleton files (.bvh, .gltf, .glb, .vrm), not coordinate tables",
                    input.display()
                ));
            }
            let Some(stance) = stance else {
                return Err(format!(
                    "{}: --stance auto is for skeleton files (.bvh, .gltf, .glb, .vrm); give the coordinate table's stance",
                    input.display()
                ));
            };
            import_table(args, stance, model_ref)
        }
        Kind::Bvh | Kind::Gltf => import_skeleton(args, matches!(kind, Kind::Bvh), stance, model_ref),
    }
}

/// Imports an OpenSim coordinate table.
fn import_table(args: &ImportArgs, stance: Stance, model_ref: String) -> Result<(Project, String), String> {
    let input = &args.input;
    let model = load_model(args.model.as_deref())?;
    let (table, warnings) = Storage::read_with_warnings(input).map_err(|e| e.to_string())?;
    for w in warnings {
        eprintln!("warning: {w}");
    }
    let settings = ImportSettings {
        units: match args.angles {
            Angles::Header => AngleUnits::FromHeader,
            Angles::Degrees => AngleUnits::Degrees,
            Angles::Radians => AngleUnits::Radians,
        },
        keyframes: args.keyframes,
        control_points: args.control_points,
        stance,
        model_ref,
        at_rest: args.at_rest.conditions(),
    };
    let imported = project_from_storage(&model, &table, &settings)?;
    if !imported.unmatched_columns.is_empty() {
        eprintln!(
            "note: {} column(s) of {} name no coordinate of the model and are ignored: {}",
            imported.unmatched_columns.len(),
            input.display(),
            imported.unmatched_columns.join(", ")
        );
    }
    if !imported.missing.is_empty() {
        eprintln!(
            "note: coordinates not in the motion keep their defaults: {}",
            imported.missing.join(", ")
        );
    }
    let mut project = imported.project;
    // The model path was given relative to the working directory; the project resolves it
    // relative to its own directory.
    project.rebase_model(Path::new("."), &base_dir(&args.out));
    let summary = format!(
        "{} frames over {} s ({}), {} DOFs, {} keyframes, {} control points, n_s = {}",
        imported.frames,
        project.spline.t_f,
        if imported.degrees { "degrees" } else { "radians" },
        project.dofs.len(),
        project.keyframes.len(),
        project.spline.control_points,
        project.solver.n_samples
    );
    Ok((project, summary))
}

/// Reads a BVH or glTF/VRM file as a skeleton motion, with the file's VRM humanoid.
fn read_skeleton(
    path: &Path,
    bvh: bool,
    clip: Option<&str>,
) -> Result<(SkeletonAnimation, Vec<(String, usize)>), String> {
    let source = path.display().to_string();
    if bvh {
        let parsed = read_bvh(path, BvhOptions { drop_tpose: true }).map_err(|e| e.to_string())?;
        let anim = SkeletonAnimation::from_bvh(&parsed, &source)?;
        if let Some(c) = clip
            && c != "motion"
        {
            return Err(format!(
                "{source}: no clip is named \"{c}\": a BVH file has one clip, \"motion\""
            ));
        }
        return Ok((anim, Vec::new()));
    }
    let options = GltfImportOptions {
        clip: clip.map(|c| ClipChoice::Name(c.to_string())),
        fps: None,
    };
    let anim = read_gltf(path, &options).map_err(|e| e.to_string())?;
    let bytes = std::fs::read(path).map_err(|e| format!("{source}: {e}"))?;
    let bones = vrm_human_bones(&bytes, &source).map_err(|e| e.to_string())?;
    Ok((anim, bones))
}

/// The full coordinates at time `t` by linear interpolation of `frames` at `times` (increasing;
/// exactly a frame where `t` is one).
fn interpolate(times: &[f64], frames: &[Vec<f64>], t: f64) -> Vec<f64> {
    let hi = times.partition_point(|&x| x < t).min(times.len() - 1);
    if times[hi] == t || hi == 0 {
        return frames[hi].clone();
    }
    let lo = hi - 1;
    let w = (t - times[lo]) / (times[hi] - times[lo]);
    frames[lo]
        .iter()
        .zip(&frames[hi])
        .map(|(a, b)| (1.0 - w) * a + w * b)
        .collect()
}

/// The project of a fitted motion (see the module doc).
fn skeleton_project(
    model: &Model,
    fit: &MotionFit,
    args: &ImportArgs,
    stance: Option<Stance>,
    model_ref: &str,
) -> Result<(Project, f64), String> {
    let t0 = fit.times[0];
    let times: Vec<f64> = fit.times.iter().map(|t| t - t0).collect();
    let t_f = times[times.len() - 1];
    if !(t_f.is_finite() && t_f > 0.0) || times.windows(2).any(|w| w[1] <= w[0]) {
        return Err(format!(
            "the clip's frame times do not increase (it lasts {t_f} s): a motion needs a duration"
        ));
    }
    let dofs = model.independent_coordinates();
    let n_k = args.keyframes;
    let keyframes: Vec<Keyframe> = (0..n_k)
        .map(|k| {
            let u = if k + 1 == n_k { 1.0 } else { k as f64 / (n_k - 1) as f64 };
            let t = if k + 1 == n_k { t_f } else { u * t_f };
            let q = interpolate(&times, &fit.frames, t);
            Keyframe {
                u,
                pose: dofs.iter().map(|&c| q[c]).collect(),
            }
        })
        .collect();
    let u: Vec<f64> = times.iter().map(|t| t / t_f).collect();
    let columns: Vec<Vec<f64>> = dofs
        .iter()
        .map(|&c| fit.frames.iter().map(|q| q[c]).collect())
        .collect();
    let at_rest = args.at_rest.conditions();
    let motion = fit_samples_at_rest(&u, &columns, args.control_points, t_f, at_rest)?;
    // How far the spline is from the frames (rotational DOFs, rad).
    let basis = motion.basis();
    let n = dofs.len();
    let (mut q, mut qd, mut qdd) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let mut worst: f64 = 0.0;
    for (i, &ui) in u.iter().enumerate() {
        motion.evaluate(&basis, ui, &mut q, &mut qd, &mut qdd);
        for (d, &c) in dofs.iter().enumerate() {
            if model.coordinates[c].motion_type == sinew_core::model::MotionType::Rotational {
                worst = worst.max((q[d] - columns[d][i]).abs());
            }
        }
    }
    let contacts = match stance {
        Some(_) => None,
        None => Some(detect_contacts(model, &times, &fit.frames)?),
    };
    let mut project = Project::new(
        model_ref,
        model,
        &dofs,
        &keyframes,
        contacts.as_ref().map_or_else(
            || ContactSchedule::constant(stance.unwrap_or(Stance::Both)),
            |c| c.schedule.clone(),
        ),
        &motion,
    )?;
    project.planted = contacts.map(|c| c.planted);
    project.at_rest = at_rest;
    project.reference = Some(ReferenceTrajectory {
        times,
        values: ByDof(project.dofs.iter().cloned().zip(columns).collect()),
    });
    project.solver.n_samples = DEFAULT_SAMPLES.min(fit.times.len());
    let [lo, hi] = DEFAULT_T_F_RANGE;
    if !(lo..=hi).contains(&t_f) {
        project.solver.t_f_range = [lo.min(0.5 * t_f), hi.max(2.0 * t_f)];
    }
    Ok((project, worst))
}

/// Imports a BVH, glTF or VRM skeleton motion.
fn import_skeleton(
    args: &ImportArgs,
    bvh: bool,
    stance: Option<Stance>,
    model_ref: String,
) -> Result<(Project, String), String> {
    let input = &args.input;
    let source = input.display().to_string();
    let model = load_model(args.model.as_deref())?;
    let choice = MapChoice::parse(&args.map).map_err(|e| format!("--map: {e}"))?;
    let (mut anim, bones) = read_skeleton(input, bvh, args.clip.as_deref())?;
    for n in &anim.notes {
        eprintln!("note: {source}: {n}");
    }
    let mapping = map_skeleton(&anim, &choice, &bones).map_err(|e| e.to_string())?;
    let described = format!("{} table ({})", mapping.table, mapping.describe(&anim));
    if !anim.has_animation {
        return Err(format!(
            "{source}: the skeleton maps onto the model (the {described}) but the file has no animation: there is \
             no motion to import (clips: {})",
            if anim.clips.is_empty() {
                "none".to_string()
            } else {
                anim.clips.join(", ")
            }
        ));
    }
    if args.from.is_some() || args.to.is_some() {
        let (from, to) = (args.from.unwrap_or(f64::NEG_INFINITY), args.to.unwrap_or(f64::INFINITY));
        if from.is_nan() || to.is_nan() || from >= to {
            return Err(format!("--from {from} --to {to}: not a time range"));
        }
        let keep: Vec<usize> = (0..anim.times.len())
            .filter(|&i| (from..=to).contains(&anim.times[i]))
            .collect();
        let t0 = keep.first().map_or(0.0, |&i| anim.times[i]);
        anim.frames = keep.iter().map(|&i| anim.frames[i].clone()).collect();
        anim.times = keep.iter().map(|&i| anim.times[i] - t0).collect();
        eprintln!(
            "note: frames from {:.4} s to {:.4} s kept: {}",
            t0,
            t0 + anim.times.last().copied().unwrap_or(0.0),
            keep.len()
        );
    }
    if anim.frames.len() < 2 {
        return Err(format!(
            "{source}: the clip has {} frame(s){}: a motion needs at least 2",
            anim.frames.len(),
            if args.from.is_some() || args.to.is_some() {
                " in --from/--to"
            } else {
                ""
            }
        ));
    }
    eprintln!("mapped {source} by the {described}");
    let options = FitOptions {
        scale: args.scale,
        up: args.up.map(|u| match u {
            UpArg::Y => UpAxis::Y,
            UpArg::Z => UpAxis::Z,
        }),
        ..FitOptions::default()
    };
    let start = Instant::now();
    let mut last = Instant::now();
    let mut progress = |done: usize, total: usize| {
        if last.elapsed() >= Duration::from_secs(1) && done < total {
            eprintln!("fitting: {done} of {total} frame fits done");
            last = Instant::now();
        }
    };
    let fit = fit_motion(&model, &anim, &mapping, &options, &mut progress)?;
    let fit_seconds = start.elapsed().as_secs_f64();
    for n in &fit.notes {
        eprintln!("note: {n}");
    }
    let (worst_frame, worst) = fit
        .fits
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.rms.total_cmp(&b.1.rms))
        .map(|(i, f)| (i, f.rms))
        .unwrap_or((0, 0.0));
    eprintln!(
        "source: hip height {:.4} units, unit {} ({:.3} m), up {}{}; scale {:.6}{}; turned {:.1}° about the vertical",
        fit.size.hip_height,
        fit.size.unit.name,
        fit.size.hip_height * fit.size.unit.metres,
        fit.up.name(),
        if fit.detected_up { " (detected)" } else { "" },
        fit.scale,
        if fit.automatic_scale {
            " (model leg length / source leg length)"
        } else {
            ""
        },
        fit.heading.to_degrees()
    );
    eprintln!(
        "fitted {} frames in {fit_seconds:.2} s: joint position error RMS mean {:.2} mm, worst {:.2} mm (frame {worst_frame}); \
         orientation RMS mean {:.2}°",
        fit.frames.len(),
        1e3 * fit.mean_rms(),
        1e3 * worst,
        (fit.fits.iter().map(|f| f.orientation_rms).sum::<f64>() / fit.fits.len() as f64).to_degrees()
    );
    let (mut project, spline_error) = skeleton_project(&model, &fit, args, stance, &model_ref)?;
    if stance.is_none() {
        let phases: Vec<String> = project
            .contact
            .phases
            .iter()
            .map(|p| format!("{:?} {:.3}–{:.3}", p.stance, p.start, p.end).to_lowercase())
            .collect();
        eprintln!("contact: {} phases (u): {}", phases.len(), phases.join(", "));
    }
    project.description = format!(
        "Imported from {source}{}: {} frames over {} s, mapped by the {described}; scale {}, up {}; fitted with joint \
         position error RMS {:.2} mm at worst; {} keyframes at evenly spaced times; the spline ({} control points per DOF) \
         is the least-squares fit of every frame; `reference` holds every fitted frame.",
        anim.clip
            .as_ref()
            .map(|c| format!(" (clip \"{c}\")"))
            .unwrap_or_default(),
        fit.frames.len(),
        project.spline.t_f,
        fit.scale,
        fit.up.name(),
        1e3 * worst,
        args.keyframes,
        args.control_points
    );
    project.check().map_err(|(f, m)| format!("field `{f}`: {m}"))?;
    project.rebase_model(Path::new("."), &base_dir(&args.out));
    let summary = format!(
        "{} frames over {} s, {} DOFs, {} keyframes, {} control points (largest deviation from the frames {:.2}°), \
         n_s = {}",
        fit.frames.len(),
        project.spline.t_f,
        project.dofs.len(),
        project.keyframes.len(),
        project.spline.control_points,
        spline_error.to_degrees(),
        project.solver.n_samples
    );
    Ok((project, summary))
}
