//! Where the network trains: the CPU (burn's `flex` backend, always built) or a CUDA GPU
//! (burn's CUDA backend, built with the `cuda` feature of this crate).

use std::fmt;
use std::str::FromStr;

use burn::prelude::Device;

use crate::error::NetError;

/// A compute device, as named on the command line: `cpu`, `cuda` (GPU 0) or `cuda:N`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ComputeDevice {
    /// burn's pure-Rust `flex` backend on the host's cores.
    #[default]
    Cpu,
    /// The CUDA GPU of this index.
    Cuda(usize),
}

impl ComputeDevice {
    /// Whether this build can run on CUDA devices (the crate's `cuda` feature).
    pub const CUDA_BUILT: bool = cfg!(feature = "cuda");

    /// The burn device (without autodiff); a CUDA device in a build without the `cuda`
    /// feature is a typed error that says how to build one.
    pub fn burn(self) -> Result<Device, NetError> {
        match self {
            ComputeDevice::Cpu => Ok(Device::flex()),
            ComputeDevice::Cuda(index) => cuda(index),
        }
    }
}

#[cfg(feature = "cuda")]
fn cuda(index: usize) -> Result<Device, NetError> {
    Ok(Device::cuda(index))
}

#[cfg(not(feature = "cuda"))]
fn cuda(index: usize) -> Result<Device, NetError> {
    Err(NetError::DeviceUnavailable {
        device: ComputeDevice::Cuda(index).to_string(),
        reason: "this build has no CUDA backend; rebuild with `cargo build --release --features foresee-net/cuda` \
                 (at run time: the NVIDIA driver, NVRTC and the CUDA headers under CUDA_PATH)"
            .into(),
    })
}

impl fmt::Display for ComputeDevice {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ComputeDevice::Cpu => write!(f, "cpu"),
            ComputeDevice::Cuda(i) => write!(f, "cuda:{i}"),
        }
    }
}

impl FromStr for ComputeDevice {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad = || format!("unknown device `{s}` (expected `cpu`, `cuda` or `cuda:N`)");
        match s.trim().to_ascii_lowercase().as_str() {
            "cpu" | "flex" => Ok(ComputeDevice::Cpu),
            "cuda" | "gpu" => Ok(ComputeDevice::Cuda(0)),
            other => match other.strip_prefix("cuda:") {
                Some(i) => i.parse().map(ComputeDevice::Cuda).map_err(|_| bad()),
                None => Err(bad()),
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_and_prints_devices() {
        for (s, d) in
            [("cpu", ComputeDevice::Cpu), ("CUDA", ComputeDevice::Cuda(0)), ("cuda:3", ComputeDevice::Cuda(3))]
        {
            assert_eq!(s.parse::<ComputeDevice>().unwrap(), d);
            assert_eq!(d.to_string().parse::<ComputeDevice>().unwrap(), d);
        }
        for bad in ["tpu", "cuda:", "cuda:-1", "cuda:x"] {
            let e = bad.parse::<ComputeDevice>().unwrap_err();
            assert!(e.contains(bad) && e.contains("cuda:N"), "{e}");
        }
    }

    #[test]
    fn cpu_is_always_there_and_cuda_needs_the_feature() {
        assert!(ComputeDevice::Cpu.burn().is_ok());
        if !ComputeDevice::CUDA_BUILT {
            let e = ComputeDevice::Cuda(1).burn().unwrap_err().to_string();
            assert!(e.contains("cuda:1") && e.contains("--features foresee-net/cuda"), "{e}");
        }
    }
}
