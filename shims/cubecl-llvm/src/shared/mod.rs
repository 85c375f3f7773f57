//! `cubecl_llvm::shared`: of the code shared by cubecl-llvm's targets, only the feature
//! narrowing cubecl-cuda 0.11.3 calls.

pub mod lowered_features;
