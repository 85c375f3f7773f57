//! `cubecl_llvm::LlvmTarget`.

/// Which machine an LLVM compilation would be for.
///
/// Needed by cubecl-cuda 0.11.3 `compiler.rs`, `CudaCompiler::new`, which builds
/// `PlironCompiler { target: cubecl_llvm::LlvmTarget::Nvptx }` for `CudaBackend::Llvm`.
/// Only that variant exists here: the CPU and AMDGPU targets belong to cubecl-cpu and
/// cubecl-hip, which this stand-in does not serve. `Clone` and `Debug` because
/// `PlironCompiler` (inside cubecl-cuda's `#[derive(Clone, Debug)] CudaCompiler`) derives them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum LlvmTarget {
    /// NVIDIA PTX, through LLVM's NVPTX back end.
    Nvptx,
}
