//! Reading a model or data file as text, with errors that name the file.

use std::path::Path;

use crate::error::{ModelError, ModelResult};

/// The file at `path` as UTF-8 text, and its name for error messages (its path as given).
/// `kind` completes the question put to a file that is not text, e.g. "an .osim file".
pub fn read_text(path: &Path, kind: &str) -> ModelResult<(String, String)> {
    let source = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| ModelError::at(&source, None, format!("cannot read: {e}")))?;
    let text = String::from_utf8(bytes).map_err(|e| {
        ModelError::at(
            &source,
            None,
            format!(
                "not UTF-8 text (byte {}): is this {kind}?",
                e.utf8_error().valid_up_to()
            ),
        )
    })?;
    Ok((text, source))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_that_is_not_text_is_named_and_asked_about() {
        let path = std::env::temp_dir().join(format!("sinew-text-file-{}.bin", std::process::id()));
        std::fs::write(&path, [b'o', b'k', 0xff, 0xfe]).unwrap();
        let err = read_text(&path, "a .vtp file").unwrap_err().to_string();
        std::fs::remove_file(&path).unwrap();
        assert!(err.contains(&path.display().to_string()), "{err}");
        assert!(err.contains("not UTF-8 text (byte 2): is this a .vtp file?"), "{err}");
        let missing = read_text(Path::new("/nonexistent/sinew.osim"), "an .osim file").unwrap_err();
        assert!(missing.to_string().contains("/nonexistent/sinew.osim"), "{missing}");
        assert!(missing.to_string().contains("cannot read"), "{missing}");
    }
}
