//! `cubecl_llvm::nvptx`: of the NVPTX target, only the PTX version cubecl-cuda 0.11.3 reads.

pub mod ptx_version;
