//! Whole-body centre of mass and its velocity.

use glam::DVec3;

use crate::data::DynamicsData;
use crate::multibody::MultibodyModel;

/// Centre of mass in ground, from poses already computed (any kinematics pass).
pub fn center_of_mass(model: &MultibodyModel, data: &DynamicsData) -> DVec3 {
    let mut sum = DVec3::ZERO;
    let mut mass = 0.0;
    for i in 0..model.bodies.len() {
        sum += data.inertia[i].first_moment;
        mass += data.inertia[i].mass;
    }
    if mass > 0.0 { sum / mass } else { DVec3::ZERO }
}

/// Velocity of the centre of mass, after a pass with velocities.
pub fn center_of_mass_velocity(model: &MultibodyModel, data: &DynamicsData) -> DVec3 {
    let mut momentum = DVec3::ZERO;
    let mut mass = 0.0;
    for i in 0..model.bodies.len() {
        momentum += data.inertia[i].apply(&data.velocity[i]).force;
        mass += data.inertia[i].mass;
    }
    if mass > 0.0 { momentum / mass } else { DVec3::ZERO }
}
