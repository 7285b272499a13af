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
        // Every error is in the message; the labels point at the first ones
        // in the source. miette pads labels with `{:width$}`, whose width
        // must fit in a u16: a label far into a long line would panic.
        Some(Box::new(
            self.errors
                .iter()
                .filter(|e| e.column <= MAX_LABEL_COLUMN)
                .take(MAX_LABELS)
                .map(|e| {
                    miette::LabeledSpan::new(
                        Some(format!("{}: {}", e.field, e.message)),
                        e.offset,
                        e.len,
                    )
                }),
        ))
    }
}

/// Most errors drawn in the source by the miette report.
const MAX_LABELS: usize = 100;
/// Labels further into their line than this (in characters) are not drawn.
const MAX_LABEL_COLUMN: usize = 10_000;

/// Where the lines of a text start, for line and column numbers of byte
/// offsets without rescanning the text for each.
#[derive(Debug, Clone)]
pub(crate) struct Lines {
    starts: Vec<usize>,
}

impl Lines {
    pub(crate) fn new(text: &str) -> Self {
        let starts = std::iter::once(0)
            .chain(text.match_indices('\n').map(|(i, _)| i + 1))
            .collect();
        Lines { starts }
    }

    /// 1-based line and column (in characters) of byte `offset` in `text`
    /// (the text this index was built from).
    pub(crate) fn line_column(&self, text: &str, offset: usize) -> (usize, usize) {
        let mut offset = offset.min(text.len());
        while !text.is_char_boundary(offset) {
            offset -= 1;
        }
        // The last line starting at or before `offset`.
        let line = self.starts.partition_point(|&s| s <= offset);
        let line_start = self.starts[line - 1];
        let before = &text[line_start..offset];
        let column = if before.is_ascii() {
            before.len()
        } else {
            before.chars().count()
        } + 1;
        (line, column)
    }
}
