//! `cubecl_llvm::nvptx::ptx_version::PtxVersion`: the PTX ISA version a driver loads.
//!
//! cubecl-cuda 0.11.3 calls [`PtxVersion::for_driver`] on every device it opens
//! (`runtime.rs`, filling `CudaCompilationOptions::ptx_version`), whichever compiler it runs,
//! so this is a real implementation. On the CUDA C++ / NVRTC route the value is carried and
//! not read: `compute/context.rs` puts it in the kernel cache's directory name for the LLVM
//! backend only (`cache_namespace`, through `Display`), and NVRTC picks its own PTX version.

use core::fmt;

/// A PTX ISA version, packed as major × 10 + minor: PTX ISA 8.7 is `87`.
///
/// Derives: `Clone`/`Copy` because cubecl-cuda copies it out of a borrowed
/// `CudaCompilationOptions` (`compiler.rs`, `ptx_version: options.ptx_version`, and
/// `compute/context.rs`, `CudaContext::new`); `Debug` because `CudaCompilationOptions` derives
/// `Debug`; `PartialEq`/`Eq`/`Hash` so it can be compared and keyed on like any version.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct PtxVersion(u32);

/// The newest PTX ISA version offered, 9.3: what cubecl-llvm 0.11.3's LLVM emits at most.
/// Kept as the ceiling so a cache directory name (`…-llvm-ptx93`) means the same as there;
/// a newer driver loads older PTX.
const NEWEST: u32 = 93;

impl PtxVersion {
    /// The newest PTX ISA version a driver of CUDA version `driver` loads, where `driver` is
    /// what `cuDriverGetVersion` writes (major × 1000 + minor × 10: CUDA 12.8 is `12080`).
    ///
    /// `None` before CUDA 10.0 (or for a negative number), where no version is chosen.
    /// The table is NVIDIA's, from the PTX ISA release notes: CUDA 10.0–10.2 brought PTX
    /// 6.3–6.5, 11.0–11.8 brought 7.0–7.8, 12.0–12.5 brought 8.0–8.5 (12.6 added none),
    /// 12.8 brought 8.7, 12.9 8.8, and 13.x brings 9.x; capped at 9.3.
    ///
    /// Needed by cubecl-cuda 0.11.3 `runtime.rs` (`PtxVersion::for_driver(driver_version)`,
    /// `driver_version: i32` as `cuDriverGetVersion` fills it) and by its tests in
    /// `compute/context.rs` (`PtxVersion::for_driver(12080)` and `(12090)`, which must differ).
    pub fn for_driver(driver: i32) -> Option<Self> {
        let driver = u32::try_from(driver).ok()?;
        let (major, minor) = (driver / 1000, driver % 1000 / 10);
        let packed = match major {
            0..=9 => return None,
            10 => 63 + minor.min(2),
            11 => 70 + minor.min(8),
            12 => match minor {
                0..=5 => 80 + minor,
                // CUDA 12.6 kept PTX 8.5; there was no CUDA 12.7 release.
                6 | 7 => 85,
                8 => 87,
                _ => 88,
            },
            13 => 90 + minor,
            _ => NEWEST,
        };
        Some(Self(packed.min(NEWEST)))
    }
}

/// `ptx87` for PTX ISA 8.7: the spelling of LLVM's NVPTX target feature.
///
/// Needed by cubecl-cuda 0.11.3 `compute/context.rs`, `cache_namespace`
/// (`format!("{fingerprint}-llvm-{ptx_version}")`).
impl fmt::Display for PtxVersion {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "ptx{}", self.0)
    }
}

#[cfg(test)]
mod tests {
    use super::PtxVersion;

    fn packed(driver: i32) -> Option<u32> {
        PtxVersion::for_driver(driver).map(|version| version.0)
    }

    #[test]
    fn each_cuda_release_gets_its_own_ptx_version() {
        assert_eq!(packed(10000), Some(63));
        assert_eq!(packed(10020), Some(65));
        assert_eq!(packed(11000), Some(70));
        assert_eq!(packed(11080), Some(78));
        assert_eq!(packed(12000), Some(80));
        assert_eq!(packed(12040), Some(84));
        assert_eq!(packed(12050), Some(85));
        assert_eq!(packed(12060), Some(85));
        assert_eq!(packed(12080), Some(87));
        assert_eq!(packed(12090), Some(88));
        assert_eq!(packed(13000), Some(90));
        assert_eq!(packed(13020), Some(92));
    }

    #[test]
    fn newer_drivers_stop_at_the_newest_version() {
        assert_eq!(packed(13030), Some(93));
        assert_eq!(packed(13090), Some(93));
        assert_eq!(packed(14000), Some(93));
    }

    #[test]
    fn drivers_older_than_cuda_10_get_none() {
        assert_eq!(packed(9020), None);
        assert_eq!(packed(0), None);
        assert_eq!(packed(-1), None);
    }

    #[test]
    fn display_names_the_target_feature() {
        assert_eq!(PtxVersion(87).to_string(), "ptx87");
        assert_ne!(PtxVersion::for_driver(12080), PtxVersion::for_driver(12090));
    }
}
