//! Errors of model loading and model-level checks, with the file and line they come from.

use std::fmt;

/// An error found while reading or checking a model, naming where it was found.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelError {
    /// The file (or other source) the problem is in; empty when not from a file.
    pub source: String,
    /// 1-based line in `source`, when known.
    pub line: Option<usize>,
    /// What is wrong, in words.
    pub message: String,
}

impl ModelError {
    /// An error with no file position.
    pub fn new(message: impl Into<String>) -> Self {
        Self {
            source: String::new(),
            line: None,
            message: message.into(),
        }
    }

    /// An error at a line of a file.
    pub fn at(source: impl Into<String>, line: Option<usize>, message: impl Into<String>) -> Self {
        Self {
            source: source.into(),
            line,
            message: message.into(),
        }
    }

    /// The same error, attributed to `source` if it had no source yet.
    pub fn in_source(mut self, source: &str) -> Self {
        if self.source.is_empty() {
            self.source = source.to_string();
        }
        self
    }
}

impl fmt::Display for ModelError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.source.is_empty(), self.line) {
            (true, _) => write!(f, "{}", self.message),
            (false, Some(line)) => write!(f, "{}:{}: {}", self.source, line, self.message),
            (false, None) => write!(f, "{}: {}", self.source, self.message),
        }
    }
}

impl std::error::Error for ModelError {}

/// Result alias for model operations.
pub type ModelResult<T> = Result<T, ModelError>;
