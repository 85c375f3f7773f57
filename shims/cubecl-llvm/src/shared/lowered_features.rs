//! `cubecl_llvm::shared::lowered_features`: what a device may advertise when cubecl's LLVM
//! backend is the one compiling for it.
//!
//! cubecl-cuda 0.11.3 `runtime.rs` builds the device's properties from what its CUDA C++
//! backend supports and, only when `CudaBackend::default()` is `CudaBackend::Llvm`, calls
//! `restrict_features(&mut device_props, GpuTarget::Nvptx)` so that kernels choosing their
//! algorithm from those properties (matmul picking `cmma`/`mma`, TMA, clusters, …) do not ask
//! for what an LLVM lowering has no form for. On the CUDA C++ / NVRTC route it is never called.
//!
//! With this stand-in a call means the LLVM backend was selected, and no kernel will compile;
//! the narrowing is still done faithfully, and the mistake is reported on stderr at once
//! (device creation) rather than at the first kernel.

use cubecl_core::ir::{
    ComplexKind, DeviceProperties, ElemType, FloatKind, IntKind, OpaqueType, Type, UIntKind, features::MmaConfig,
};

/// The GPU target a device's advertised features are narrowed for.
///
/// Needed by cubecl-cuda 0.11.3 `runtime.rs` (`GpuTarget::Nvptx`). The AMDGPU variant of the
/// original is cubecl-hip's and does not exist here.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum GpuTarget {
    /// NVIDIA GPUs, through LLVM's NVPTX back end.
    Nvptx,
}

/// Removes from `props` what an LLVM lowering for `target` has no form for.
///
/// For [`GpuTarget::Nvptx`]:
/// - `cmma` (WMMA fragments) keeps f16 × f16 into f16 or f32, bf16 × bf16 into f32, and
///   tf32 × tf32 into f32 at 16×16×8 only;
/// - `mma` (`mma.sync`) keeps f16 × f16 and bf16 × bf16 into f32, 8-bit integers (signed or
///   unsigned, each operand either) into i32, and tf32 × tf32 into f32 at m16 n8 with k 4 or 8;
/// - `ldmatrix`/`stmatrix` stay as advertised.
///
/// Then, whatever the target: no cube-level `cube_mma`, no `scaled_mma`, no tensor addressing
/// in `cmma`; no tensor cores at all when neither `cmma` nor `mma` has a form left; no TMA,
/// cube clusters or async copies, and none of the opaque `TensorMap`/`Barrier` types behind
/// them; no complex types; and atomics only on scalars, never on bf16.
///
/// Needed by cubecl-cuda 0.11.3 `runtime.rs`, on the LLVM route only (see the module docs).
pub fn restrict_features(props: &mut DeviceProperties, target: GpuTarget) {
    crate::warn_llvm_backend_selected();

    match target {
        GpuTarget::Nvptx => {
            let matmul = &mut props.features.matmul;
            matmul.cmma.retain(nvptx_lowers_wmma);
            matmul.mma.retain(nvptx_lowers_mma_sync);
        }
    }
    drop_what_no_gpu_lowering_has(props);
}

/// Whether LLVM's NVPTX back end has a WMMA fragment form for `config`.
fn nvptx_lowers_wmma(config: &MmaConfig) -> bool {
    use ElemType::Float;
    match (config.a_type, config.b_type, config.cd_type) {
        (Float(FloatKind::F16), Float(FloatKind::F16), Float(FloatKind::F16 | FloatKind::F32)) => true,
        (Float(FloatKind::BF16), Float(FloatKind::BF16), Float(FloatKind::F32)) => true,
        (Float(FloatKind::TF32), Float(FloatKind::TF32), Float(FloatKind::F32)) => {
            (config.m, config.n, config.k) == (16, 16, 8)
        }
        _ => false,
    }
}

/// Whether LLVM's NVPTX back end has an `mma.sync` form for `config`.
fn nvptx_lowers_mma_sync(config: &MmaConfig) -> bool {
    use ElemType::{Float, Int, UInt};
    match (config.a_type, config.b_type, config.cd_type) {
        (Float(FloatKind::F16), Float(FloatKind::F16), Float(FloatKind::F32)) => true,
        (Float(FloatKind::BF16), Float(FloatKind::BF16), Float(FloatKind::F32)) => true,
        (Int(IntKind::I8) | UInt(UIntKind::U8), Int(IntKind::I8) | UInt(UIntKind::U8), Int(IntKind::I32)) => true,
        (Float(FloatKind::TF32), Float(FloatKind::TF32), Float(FloatKind::F32)) => {
            config.m == 16 && config.n == 8 && matches!(config.k, 4 | 8)
        }
        _ => false,
    }
}

/// The part of the narrowing that holds for every GPU target.
fn drop_what_no_gpu_lowering_has(props: &mut DeviceProperties) {
    let matmul = &mut props.features.matmul;
    matmul.cube_mma.clear();
    matmul.scaled_mma.clear();
    matmul.cmma_tensor_addressing = false;
    let no_matrix_form = matmul.cmma.is_empty() && matmul.mma.is_empty();
    if no_matrix_form {
        props.hardware.num_tensor_cores = None;
        props.hardware.min_tensor_cores_dim = None;
    }

    let features = &mut props.features;
    features.tma = Default::default();
    features.cube_cluster = false;
    features.copy_async = false;

    let types = &mut features.types;
    types.opaque.remove(&OpaqueType::TensorMap);
    types.opaque.remove(&OpaqueType::Barrier);
    types.complex.clear();
    types.elem.remove(&ElemType::Complex(ComplexKind::C32));
    types.elem.remove(&ElemType::Complex(ComplexKind::C64));
    types.atomic.retain(|ty, _| atomic_is_lowered(ty));
}

/// Whether an atomic of type `ty` (as the keys of `Types::atomic` spell it) is kept: a single
/// lane (a vector `atomicrmw` is no one instruction), and not bf16.
fn atomic_is_lowered(ty: &Type) -> bool {
    ty.vector_size() == 1 && scalar_of(ty) != Some(ElemType::Float(FloatKind::BF16))
}

/// The element type under any atomic or vector wrapping, if there is one.
fn scalar_of(ty: &Type) -> Option<ElemType> {
    match ty {
        Type::Scalar(elem) => Some(*elem),
        Type::Vector(inner, _) | Type::Atomic(inner) => scalar_of(inner),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(a: ElemType, cd: ElemType, (m, n, k): (u32, u32, u32)) -> MmaConfig {
        MmaConfig { a_type: a, b_type: a, cd_type: cd, m, n, k }
    }

    const F16: ElemType = ElemType::Float(FloatKind::F16);
    const BF16: ElemType = ElemType::Float(FloatKind::BF16);
    const TF32: ElemType = ElemType::Float(FloatKind::TF32);
    const F32: ElemType = ElemType::Float(FloatKind::F32);
    const I8: ElemType = ElemType::Int(IntKind::I8);
    const I32: ElemType = ElemType::Int(IntKind::I32);

    #[test]
    fn wmma_keeps_the_half_bf16_and_one_tf32_forms() {
        assert!(nvptx_lowers_wmma(&config(F16, F16, (16, 16, 16))));
        assert!(nvptx_lowers_wmma(&config(F16, F32, (16, 16, 16))));
        assert!(nvptx_lowers_wmma(&config(BF16, F32, (16, 16, 16))));
        assert!(!nvptx_lowers_wmma(&config(BF16, BF16, (16, 16, 16))));
        assert!(nvptx_lowers_wmma(&config(TF32, F32, (16, 16, 8))));
        assert!(!nvptx_lowers_wmma(&config(TF32, F32, (16, 8, 8))));
        assert!(!nvptx_lowers_wmma(&config(I8, I32, (16, 16, 16))));
    }

    #[test]
    fn mma_sync_keeps_f32_accumulators_bytes_and_two_tf32_shapes() {
        assert!(nvptx_lowers_mma_sync(&config(F16, F32, (16, 8, 16))));
        assert!(!nvptx_lowers_mma_sync(&config(F16, F16, (16, 8, 16))));
        assert!(nvptx_lowers_mma_sync(&config(BF16, F32, (16, 8, 16))));
        assert!(nvptx_lowers_mma_sync(&config(I8, I32, (16, 8, 32))));
        let mixed = MmaConfig { b_type: ElemType::UInt(UIntKind::U8), ..config(I8, I32, (16, 8, 32)) };
        assert!(nvptx_lowers_mma_sync(&mixed));
        assert!(nvptx_lowers_mma_sync(&config(TF32, F32, (16, 8, 4))));
        assert!(nvptx_lowers_mma_sync(&config(TF32, F32, (16, 8, 8))));
        assert!(!nvptx_lowers_mma_sync(&config(TF32, F32, (16, 8, 16))));
        assert!(!nvptx_lowers_mma_sync(&config(TF32, F32, (16, 16, 8))));
    }

    #[test]
    fn atomics_keep_scalars_other_than_bf16() {
        assert!(atomic_is_lowered(&Type::atomic(Type::new(F32))));
        assert!(!atomic_is_lowered(&Type::atomic(Type::new(BF16))));
        assert!(!atomic_is_lowered(&Type::atomic(Type::new(F32).with_vector_size(2))));
    }
}
