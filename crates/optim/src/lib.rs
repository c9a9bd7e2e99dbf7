//! Sinew's optimization layer: motions as B-spline trajectories, per-sample force sharing, the
//! infeasibility K, the SQP feasibility repair and spacetime optimization, fatigue retargetting.

mod active_rows;
pub mod at_rest;
pub mod bounded_least_squares;
pub mod bspline;
pub mod constrained_sqp;
pub mod contact;
pub mod dual_active_set;
pub mod face_cuts;
pub mod fatigue_retarget;
pub mod feasibility;
pub mod force_sharing;
pub mod gait;
pub mod in_place_qp;
pub mod joint_limits;
pub mod keyframe_fit;
pub mod kick;
pub mod lower_triangular;
pub mod motion;
pub mod motion_io;
pub mod objective;
pub mod project;
pub mod quasi_newton;
pub mod repair;

pub mod sample;
pub mod spacetime;
pub mod spline_fit;
pub mod sqp;
pub mod standup;
pub mod static_optimization;
pub mod step_qp;
#[cfg(test)]
mod test_rng;
