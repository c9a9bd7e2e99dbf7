//! `sinew report`'s figures and index: one file per figure, drawn with plotters into an RGB
//! buffer and written as PNG (see [`canvas`]), from one evaluation of the project's motion
//! ([`evaluation`]).

pub mod canvas;
pub mod evaluation;
pub mod fatigue;
pub mod index;
pub mod infeasibility;
pub mod joint_angles;
pub mod muscle_forces;
pub mod zmp_path;
