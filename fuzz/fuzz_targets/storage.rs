//! `.mot`/`.sto` text → `Storage::parse`, then the coordinate mapping onto the default model
//! (with the file's own angle units and with degrees forced).
#![no_main]

use libfuzzer_sys::fuzz_target;
use sinew_core::Model;
use sinew_core::coordinate_table::{AngleUnits, coordinates_from_storage};
use sinew_core::default_model::default_model;
use sinew_core::storage::Storage;

static MODEL: std::sync::OnceLock<Model> = std::sync::OnceLock::new();

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok((table, _warnings)) = Storage::parse(text, "fuzz.mot") {
        let model = MODEL.get_or_init(default_model);
        for units in [AngleUnits::FromHeader, AngleUnits::Degrees] {
            let _ = coordinates_from_storage(model, &table, units);
        }
    }
});
