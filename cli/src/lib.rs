//! tros command-line library (in progress).
