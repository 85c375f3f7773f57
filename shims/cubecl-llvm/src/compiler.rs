//! `cubecl_llvm::{PlironCompiler, PlironOptions, PlironArtifact, NvptxModule}`: the LLVM
//! backend's compiler, as cubecl-cuda 0.11.3 `compiler.rs` names it, compiling nothing.
//!
//! cubecl-cuda keeps both of its compilers in `CudaCompiler` (`Cpp(CppCompiler<Cuda>)` and
//! `Llvm(cubecl_llvm::PlironCompiler)`) and, in `CudaRepresentation`, both outputs
//! (`Llvm(cubecl_llvm::NvptxModule)`), so these types must exist for it to build. Which one
//! runs is `CudaBackend::default()`: the C++ one when cubecl-cuda's `cpp` feature is on
//! (cubecl forwards it as `cuda-cpp`), the LLVM one otherwise. On the C++ / NVRTC route none
//! of this is constructed or called.

use cubecl_core::{
    CompilationError, Compiler,
    environment::backtrace::BackTrace,
    ir::{amd::GfxArch, attributes::BufferIOAttr, nvidia::SmArch},
    prelude::KernelDefinition,
};

use crate::{LlvmTarget, nvptx::ptx_version::PtxVersion};

/// What a kernel compiled through this stand-in gets back, and what it prints to stderr once.
pub const NVRTC_ONLY: &str = "cubecl-llvm is foresee's stand-in (shims/cubecl-llvm): cubecl-cuda's \
LLVM -> PTX compiler is not built into foresee, whose CUDA build uses the CUDA C++ / NVRTC \
compiler only. Select it by enabling cubecl-cuda's `cpp` feature (cubecl's `cuda-cpp` feature), \
which makes `CudaBackend::default()` the C++ backend, or construct \
`CudaCompiler::new(CudaBackend::Cpp)`.";

/// The compiler behind cubecl-cuda's `CudaBackend::Llvm`.
///
/// Needed by cubecl-cuda 0.11.3 `compiler.rs`: `CudaCompiler::Llvm(cubecl_llvm::PlironCompiler)`
/// (inside `#[derive(Clone, Debug)]`, hence the same derives here), built in `CudaCompiler::new`
/// as `PlironCompiler { target: cubecl_llvm::LlvmTarget::Nvptx }`, and called through the
/// [`Compiler`] trait (`compiler.compile(kernel, &pliron_options)?`, `compiler.lang_tag()`).
#[derive(Clone, Debug)]
pub struct PlironCompiler {
    /// Which machine the compilation would be for.
    pub target: LlvmTarget,
}

/// Options of one LLVM compilation.
///
/// Needed by cubecl-cuda 0.11.3 `compiler.rs`, `CudaCompiler::compile`, which builds
/// `PlironOptions { arch: None, sm_arch, ptx_version, grid_constants, ..Default::default() }`
/// (hence `Default`); `Clone` and `Debug` because the trait's `CompilationOptions` needs
/// `Debug` and an options struct is cloned like any other.
#[derive(Clone, Debug, Default)]
pub struct PlironOptions {
    /// The AMD GPU architecture; cubecl-cuda passes `None`.
    pub arch: Option<GfxArch>,
    /// The NVIDIA device, as the runtime read its compute capability.
    pub sm_arch: Option<SmArch>,
    /// The PTX ISA version to emit.
    pub ptx_version: Option<PtxVersion>,
    /// Whether scalars and static metadata travel in the kernel parameter block.
    pub grid_constants: bool,
}

/// One compiled kernel, as the LLVM compiler would hand it back.
///
/// Needed by cubecl-cuda 0.11.3 `compiler.rs`, which matches
/// `cubecl_llvm::PlironArtifact::NvptxCode(module)` (followed by `_ => unreachable!(..)`,
/// which, with this single variant, is only an unreachable-pattern warning there).
#[derive(Clone, Debug)]
pub enum PlironArtifact {
    /// PTX for the CUDA driver.
    NvptxCode(NvptxModule),
}

/// A kernel compiled to PTX: never built by this stand-in.
///
/// Needed by cubecl-cuda 0.11.3: `compiler.rs` (`CudaRepresentation::Llvm(NvptxModule)`, shown
/// with `Debug`, reading `shared_memory_size`, `io` and `ir`) and `compute/context.rs`
/// (`load_emitted_ptx`, reading `ptx` as the `Vec<c_char>` that `load_ptx` takes, and
/// `shared_memory_size`).
#[derive(Clone, Debug)]
pub struct NvptxModule {
    /// The PTX assembly, NUL-terminated.
    pub ptx: Vec<core::ffi::c_char>,
    /// The kernel's entry point symbol.
    pub entrypoint: String,
    /// The LLVM IR the PTX came from, for logs.
    pub ir: String,
    /// Dynamic shared memory a launch must reserve, in bytes.
    pub shared_memory_size: usize,
    /// What the kernel does with each buffer binding, in binding order.
    pub io: Vec<BufferIOAttr>,
}

/// The trait `Compiler::Representation` must be `Display`: the IR, as for logs.
impl core::fmt::Display for PlironArtifact {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PlironArtifact::NvptxCode(module) => f.write_str(&module.ir),
        }
    }
}

/// Needed by cubecl-cuda 0.11.3 `compiler.rs`, `impl Compiler for CudaCompiler`, which calls
/// `compile` and `lang_tag` on the wrapped `PlironCompiler` with this trait in scope
/// (`cubecl_server::compiler::Compiler`, the same trait as `cubecl_core::Compiler`).
impl Compiler for PlironCompiler {
    type Representation = PlironArtifact;
    type CompilationOptions = PlironOptions;

    /// Always an error naming the CUDA C++ / NVRTC compiler and how to select it: there is no
    /// LLVM here to compile with.
    fn compile(
        &mut self,
        _kernel: KernelDefinition,
        _compilation_options: &PlironOptions,
    ) -> Result<PlironArtifact, CompilationError> {
        crate::warn_llvm_backend_selected();
        Err(CompilationError::Generic { reason: NVRTC_ONLY.to_string(), backtrace: BackTrace::capture() })
    }

    fn buffer_io(repr: &PlironArtifact) -> Option<Vec<BufferIOAttr>> {
        match repr {
            PlironArtifact::NvptxCode(module) => Some(module.io.clone()),
        }
    }

    /// `ll`, LLVM IR's extension (cubecl-cuda itself answers `"ll"` for its LLVM backend).
    fn extension(&self) -> &'static str {
        "ll"
    }

    /// `llvm`: the language a precompiled kernel would have to name for this compiler.
    fn lang_tag(&self) -> &'static str {
        "llvm"
    }
}
