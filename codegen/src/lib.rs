//! The tros symbolic compiler (in progress).
