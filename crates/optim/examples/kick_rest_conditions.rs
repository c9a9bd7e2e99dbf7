//! The kick (paper §9.1) repaired and optimized for ankle height (eq 39) under the rest
//! conditions given on the command line, overriding the project's: `start`, `end`, both or
//! neither. Prints the repair, the optimization and, per sample, the ankle's height, the right
//! hip's and knee's angles and the hip's angular velocity: what `sinew_optim::kick` cites.
//!
//! ```sh
//! cargo run --release -p sinew-optim --example kick_rest_conditions -- start
//! SINEW_MAX_ITERATIONS=600 cargo run --release -p sinew-optim --example kick_rest_conditions -- start end
//! ```

use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use sinew_core::default_model::default_model;
use sinew_dynamics::forward_kinematics::forward_kinematics_positions;
use sinew_optim::at_rest::AtRest;
use sinew_optim::objective::{BodyPoint, Objective};
use sinew_optim::project::Project;
use sinew_optim::repair::repair;
use sinew_optim::sample::SampleWorkspace;
use sinew_optim::spacetime::optimize;

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some(bad) = args.iter().find(|a| *a != "start" && *a != "end") {
        return Err(format!(
            "unknown argument '{bad}': give `start`, `end`, both or neither"
        ));
    }
    let mut project = Project::kick()?;
    project.at_rest = AtRest {
        start: args.iter().any(|a| a == "start"),
        end: args.iter().any(|a| a == "end"),
    };
    project.set_motion(&sinew_optim::motion::SplineMotion::from_keyframes_at_rest(
        &project.keyframe_poses()?,
        project.spline.control_points,
        project.spline.t_f,
        project.at_rest,
    )?)?;
    let max_iterations = match std::env::var("SINEW_MAX_ITERATIONS") {
        Ok(v) => v
            .parse()
            .map_err(|_| format!("SINEW_MAX_ITERATIONS: '{v}' is not a count"))?,
        Err(_) => project.solver.max_iterations,
    };
    let (problem, sketch) = project.to_problem(default_model())?;
    let settings = project.repair_settings();
    let cancel = Arc::new(AtomicBool::new(false));
    let repaired = repair(&problem, &sketch, &settings, Arc::clone(&cancel), |_| {})?;
    println!(
        "rest {:?}: repair feasible {} (max K {:.3}) in {} iterations, {:.1} s",
        project.at_rest, repaired.feasible, repaired.final_max_k, repaired.iterations, repaired.wall_seconds
    );
    let ankle = BodyPoint::parse(&problem.body.model, "ankle_r")?;
    let objective = Objective::Height { point: ankle.clone() };
    let result = optimize(
        &problem,
        &repaired.motion,
        &objective,
        settings.epsilon,
        max_iterations,
        cancel,
    )?;
    println!(
        "optimize: feasible {} (max K {:.4}) in {} iterations, {:.1} s ({}); t_f {:.3} s; rest kept: {}",
        result.feasible,
        result.final_max_k,
        result.iterations,
        result.wall_seconds,
        result.termination,
        result.motion.t_f,
        project.at_rest.holds(&result.motion, 1e-9)
    );
    let model = &problem.body.model;
    let dof = |name: &str| {
        let c = model.coordinate_index(name).ok_or(format!("no coordinate {name}"))?;
        problem
            .dofs
            .iter()
            .position(|&d| d == c)
            .ok_or(format!("{name} is not a DOF"))
    };
    let (hip, knee) = (dof("hip_flexion_r")?, dof("knee_angle_r")?);
    for (label, motion) in [("sketch", &sketch), ("optimized", &result.motion)] {
        println!("{label}: u, ankle height (m), hip flexion (°), knee angle (°), hip velocity (°/s)");
        let basis = motion.basis();
        let nd = motion.dofs;
        let (mut mq, mut mqd, mut mqdd) = (vec![0.0; nd], vec![0.0; nd], vec![0.0; nd]);
        let mut q = model.default_coordinates();
        let mut ws = SampleWorkspace::new(&problem.body);
        for i in 0..problem.n_samples {
            let u = problem.sample_u(i);
            motion.evaluate(&basis, u, &mut mq, &mut mqd, &mut mqdd);
            for (d, &c) in problem.dofs.iter().enumerate() {
                q[c] = mq[d];
            }
            forward_kinematics_positions(&problem.body.tree, &mut ws.dynamics, &q);
            println!(
                "  {u:.3}  {:.3}  {:6.1}  {:6.1}  {:6.1}",
                ws.dynamics.point(ankle.body, ankle.location).y,
                mq[hip].to_degrees(),
                mq[knee].to_degrees(),
                mqd[hip].to_degrees()
            );
        }
    }
    Ok(())
}
