//! `sinew model info`: segments, degrees of freedom with ranges, muscles with parameters.

use std::path::Path;

use serde::Serialize;
use sinew_core::Model;
use sinew_core::model::{MotionType, PathPointKind};
use sinew_muscle::GeometryPlan;

use crate::model_source::load_model;

#[derive(Serialize)]
struct Segment<'a> {
    name: &'a str,
    parent: &'a str,
    joint: &'a str,
    mass: f64,
    mass_center: [f64; 3],
}

#[derive(Serialize)]
struct Dof<'a> {
    name: &'a str,
    joint: &'a str,
    motion_type: MotionType,
    default_value: f64,
    range: [f64; 2],
    locked: bool,
    coupled: bool,
    #[serde(skip_serializing_if = "Option::is_none")]
    strength: Option<f64>,
}

#[derive(Serialize)]
struct MuscleInfo<'a> {
    name: &'a str,
    class: String,
    max_isometric_force: f64,
    optimal_fiber_length: f64,
    tendon_slack_length: f64,
    pennation_angle_at_optimal: f64,
    max_contraction_velocity: f64,
    pcsa_cm2: f64,
    path_points: usize,
    conditional_points: usize,
    moving_points: usize,
    crosses: Vec<&'a str>,
}

#[derive(Serialize)]
struct Group<'a> {
    name: &'a str,
    muscles: Vec<&'a str>,
}

#[derive(Serialize)]
struct Info<'a> {
    name: &'a str,
    origin: &'a str,
    total_mass: f64,
    segments: Vec<Segment<'a>>,
    dofs: Vec<Dof<'a>>,
    muscles: Vec<MuscleInfo<'a>>,
    groups: Vec<Group<'a>>,
    soles: Vec<&'a str>,
}

fn collect<'a>(model: &'a Model, plan: &GeometryPlan) -> Info<'a> {
    let segments = model
        .bodies
        .iter()
        .enumerate()
        .map(|(i, b)| {
            let j = &model.joints[i];
            Segment {
                name: &b.name,
                parent: j.parent.map_or("ground", |p| model.bodies[p].name.as_str()),
                joint: &j.name,
                mass: b.mass,
                mass_center: b.mass_center.to_array(),
            }
        })
        .collect();
    let dofs = model
        .coordinates
        .iter()
        .enumerate()
        .map(|(i, c)| Dof {
            name: &c.name,
            joint: &model.joints[c.joint].name,
            motion_type: c.motion_type,
            default_value: c.default_value,
            range: c.range,
            locked: c.locked,
            coupled: model.is_dependent(i),
            strength: c.strength,
        })
        .collect();
    let muscles = model
        .muscles
        .iter()
        .enumerate()
        .map(|(i, m)| MuscleInfo {
            name: &m.name,
            class: format!("{:?}", m.class),
            max_isometric_force: m.max_isometric_force,
            optimal_fiber_length: m.optimal_fiber_length,
            tendon_slack_length: m.tendon_slack_length,
            pennation_angle_at_optimal: m.pennation_angle_at_optimal,
            max_contraction_velocity: m.max_contraction_velocity,
            pcsa_cm2: m.pcsa() * 1e4,
            path_points: m.path.len(),
            conditional_points: m
                .path
                .iter()
                .filter(|p| matches!(p.kind, PathPointKind::Conditional { .. }))
                .count(),
            moving_points: m
                .path
                .iter()
                .filter(|p| matches!(p.kind, PathPointKind::Moving { .. }))
                .count(),
            crosses: plan
                .crossed_coordinates(i)
                .map(|c| model.coordinates[c].name.as_str())
                .collect(),
        })
        .collect();
    let groups = model
        .groups
        .iter()
        .map(|g| Group {
            name: &g.name,
            muscles: g.muscles.iter().map(|&m| model.muscles[m].name.as_str()).collect(),
        })
        .collect();
    Info {
        name: &model.name,
        origin: &model.origin,
        total_mass: model.total_mass(),
        segments,
        dofs,
        muscles,
        groups,
        soles: model.soles.iter().map(|s| s.name.as_str()).collect(),
    }
}

fn print_text(info: &Info) {
    println!("model {}  ({})", info.name, info.origin);
    println!("total mass {:.3} kg", info.total_mass);
    println!("\n{} segments:", info.segments.len());
    println!(
        "  {:<14} {:<12} {:<14} {:>9}  mass centre (m)",
        "name", "parent", "joint", "mass kg"
    );
    for s in &info.segments {
        println!(
            "  {:<14} {:<12} {:<14} {:>9.4}  ({:.4}, {:.4}, {:.4})",
            s.name, s.parent, s.joint, s.mass, s.mass_center[0], s.mass_center[1], s.mass_center[2]
        );
    }
    println!("\n{} degrees of freedom:", info.dofs.len());
    for d in &info.dofs {
        let (unit, k) = match d.motion_type {
            MotionType::Translational => ("m", 1.0),
            _ => ("deg", 1.0f64.to_degrees()),
        };
        let mut flags = String::new();
        if d.locked {
            flags.push_str(" locked");
        }
        if d.coupled {
            flags.push_str(" coupled");
        }
        if let Some(s) = d.strength {
            flags.push_str(&format!(" torque-driven, strength {s} N·m"));
        }
        println!(
            "  {:<18} {:<14} default {:>8.3} {unit:<3} range [{:>9.3}, {:>9.3}] {unit}{flags}",
            d.name,
            d.joint,
            d.default_value * k,
            d.range[0] * k,
            d.range[1] * k
        );
    }
    println!("\n{} muscles:", info.muscles.len());
    println!(
        "  {:<12} {:<22} {:>8} {:>7} {:>7} {:>6} {:>6} {:>4}  crosses",
        "name", "class", "F0 N", "l_o m", "l_ts m", "α deg", "PCSA", "pts"
    );
    for m in &info.muscles {
        println!(
            "  {:<12} {:<22} {:>8.1} {:>7.4} {:>7.4} {:>6.1} {:>6.1} {:>4}  {}",
            m.name,
            m.class,
            m.max_isometric_force,
            m.optimal_fiber_length,
            m.tendon_slack_length,
            m.pennation_angle_at_optimal.to_degrees(),
            m.pcsa_cm2,
            m.path_points,
            m.crosses.join(" ")
        );
    }
    if !info.groups.is_empty() {
        println!("\n{} muscle groups:", info.groups.len());
        for g in &info.groups {
            println!("  {:<24} {}", g.name, g.muscles.join(" "));
        }
    }
    if !info.soles.is_empty() {
        println!("\nsoles: {}", info.soles.join(" "));
    }
}

pub fn run(model: Option<&Path>, json: bool) -> Result<(), String> {
    let model = load_model(model)?;
    let plan = GeometryPlan::new(&model)?;
    let info = collect(&model, &plan);
    if json {
        let text = serde_json::to_string_pretty(&info).map_err(|e| e.to_string())?;
        println!("{text}");
    } else {
        print_text(&info);
    }
    Ok(())
}
