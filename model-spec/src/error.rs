//! Errors of a spec file: each one located (file, line, column, byte span) and
//! named by the dotted path of the field it is about. All errors of a file are
//! reported together; [`SpecErrors`] renders them as plain lines (`Display`)
//! or as one miette report with a label per error.

use std::fmt;

/// One mistake in a spec file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SpecError {
    pub file: String,
    /// 1-based line.
    pub line: usize,
    /// 1-based column, in characters.
    pub column: usize,
    /// Byte offset of the span in the file.
    pub offset: usize,
    /// Byte length of the span.
    pub len: usize,
    /// Dotted path of the field, e.g. `tether.cable.elements` or `node[0].mass`.
    pub field: String,
    /// What was expected.
    pub message: String,
}

impl fmt::Display for SpecError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{}:{}:{}: {}: {}",
            self.file, self.line, self.column, self.field, self.message
        )
    }
}

impl std::error::Error for SpecError {}

/// All the errors of one spec file, in the order they appear in the file.
#[derive(Debug, Clone)]
pub struct SpecErrors {
    pub file: String,
    pub errors: Vec<SpecError>,
    /// The file's text and name, for rendering the errors in context (miette).
    pub source: miette::NamedSource<String>,
}

impl SpecErrors {
    /// One line per error, `file:line:column: field: message`.
    pub fn lines(&self) -> Vec<String> {
        self.errors.iter().map(ToString::to_string).collect()
    }
}

impl fmt::Display for SpecErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.errors.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

impl std::error::Error for SpecErrors {}

impl miette::Diagnostic for SpecErrors {
    fn code<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        Some(Box::new("tros::spec"))
    }

    fn help<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        Some(Box::new(
            "the spec language is described in model-spec/README.md",
        ))
    }

    fn source_code(&self) -> Option<&dyn miette::SourceCode> {
        Some(&self.source)
    }

    fn labels(&self) -> Option<Box<dyn Iterator<Item = miette::LabeledSpan> + '_>> {
        Some(Box::new(self.errors.iter().map(|e| {
            miette::LabeledSpan::new(Some(format!("{}: {}", e.field, e.message)), e.offset, e.len)
        })))
    }
}

/// 1-based line and column (in characters) of byte `offset` in `text`.
pub(crate) fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = text[line_start..offset].chars().count() + 1;
    (line, column)
}
