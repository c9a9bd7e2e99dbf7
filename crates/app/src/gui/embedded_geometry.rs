//! The default model's bone meshes, built into the program (`assets/geometry/`: gait2392's
//! `.vtp` files, CC BY 3.0, see the README there), so that a fresh clone and an installed binary
//! draw them with no files beside it.

/// Each shipped mesh: its file name and its text.
const EMBEDDED: [(&str, &str); 19] = [
    ("sacrum.vtp", include_str!("../../../../assets/geometry/sacrum.vtp")),
    ("pelvis.vtp", include_str!("../../../../assets/geometry/pelvis.vtp")),
    ("l_pelvis.vtp", include_str!("../../../../assets/geometry/l_pelvis.vtp")),
    ("femur_r.vtp", include_str!("../../../../assets/geometry/femur_r.vtp")),
    ("femur_l.vtp", include_str!("../../../../assets/geometry/femur_l.vtp")),
    ("tibia_r.vtp", include_str!("../../../../assets/geometry/tibia_r.vtp")),
    ("fibula.vtp", include_str!("../../../../assets/geometry/fibula.vtp")),
    ("tibia_l.vtp", include_str!("../../../../assets/geometry/tibia_l.vtp")),
    ("l_fibula.vtp", include_str!("../../../../assets/geometry/l_fibula.vtp")),
    ("talus.vtp", include_str!("../../../../assets/geometry/talus.vtp")),
    ("foot.vtp", include_str!("../../../../assets/geometry/foot.vtp")),
    ("bofoot.vtp", include_str!("../../../../assets/geometry/bofoot.vtp")),
    ("l_talus.vtp", include_str!("../../../../assets/geometry/l_talus.vtp")),
    ("l_foot.vtp", include_str!("../../../../assets/geometry/l_foot.vtp")),
    ("l_bofoot.vtp", include_str!("../../../../assets/geometry/l_bofoot.vtp")),
    (
        "hat_spine.vtp",
        include_str!("../../../../assets/geometry/hat_spine.vtp"),
    ),
    ("hat_jaw.vtp", include_str!("../../../../assets/geometry/hat_jaw.vtp")),
    (
        "hat_skull.vtp",
        include_str!("../../../../assets/geometry/hat_skull.vtp"),
    ),
    ("hat_ribs.vtp", include_str!("../../../../assets/geometry/hat_ribs.vtp")),
];

/// The text of the shipped mesh named `file` (a bare file name, e.g. `femur_r.vtp`).
pub fn embedded_mesh(file: &str) -> Option<&'static str> {
    EMBEDDED.iter().find(|(name, _)| *name == file).map(|(_, text)| *text)
}

/// The file names of the shipped meshes.
pub fn embedded_mesh_names() -> impl Iterator<Item = &'static str> {
    EMBEDDED.iter().map(|(name, _)| *name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_mesh_of_the_default_model_is_built_in() {
        let model = sinew_core::default_model::default_model();
        let mut used: Vec<&str> = model
            .bodies
            .iter()
            .flat_map(|b| b.meshes.iter().map(|m| m.file.as_str()))
            .collect();
        used.sort_unstable();
        let mut shipped: Vec<&str> = embedded_mesh_names().collect();
        shipped.sort_unstable();
        assert_eq!(used, shipped);
        assert!(embedded_mesh("femur_r.vtp").is_some_and(|t| t.contains("PolyData")));
        assert!(embedded_mesh("treadmill.vtp").is_none());
    }
}
