//! **foresee's stand-in for `cubecl-llvm` 0.11.3** — not tracel-ai's crate.
//!
//! cubecl-cuda 0.11.3 depends on cubecl-llvm unconditionally, and cubecl-llvm's build script
//! downloads an LLVM bundle. foresee builds offline and compiles its CUDA kernels with the
//! CUDA C++ → NVRTC compiler only, so this crate takes cubecl-llvm's place (through
//! `[patch.crates-io]`) with exactly the items cubecl-cuda 0.11.3 names, at the same paths:
//!
//! | item | used by cubecl-cuda 0.11.3 at |
//! |------|-------------------------------|
//! | [`nvptx::ptx_version::PtxVersion`] | `runtime.rs`, `compiler.rs`, `compute/context.rs` |
//! | [`shared::lowered_features::GpuTarget`], [`shared::lowered_features::restrict_features`] | `runtime.rs` |
//! | [`PlironCompiler`], [`LlvmTarget`], [`PlironOptions`], [`PlironArtifact`], [`NvptxModule`] | `compiler.rs` |
//!
//! `PtxVersion` and `restrict_features` are implemented for real. [`PlironCompiler`] compiles
//! nothing: its `compile` returns an error naming the fix (see [`NVRTC_ONLY`]).
//!
//! None of the code is copied from cubecl; it is written against cubecl-cuda's call sites.

#![forbid(unsafe_code)]

mod compiler;
pub mod nvptx;
pub mod shared;
mod target;

pub use compiler::{NVRTC_ONLY, NvptxModule, PlironArtifact, PlironCompiler, PlironOptions};
pub use target::LlvmTarget;

/// Prints [`NVRTC_ONLY`] to stderr, once per process.
///
/// Called where cubecl-cuda has chosen its LLVM backend (its `restrict_features` call at device
/// creation, and every `PlironCompiler::compile`), because a `CompilationError::Generic` reads
/// as a refusal, and an autotuner may skip a refused candidate without showing why.
pub(crate) fn warn_llvm_backend_selected() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| eprintln!("{NVRTC_ONLY}"));
}
