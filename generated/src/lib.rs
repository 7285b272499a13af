//! Kernels compiled from model-spec/models (in progress).
