//! Which device the network runs on, as the command line and the Python module name it:
//! `cpu` (burn-flex, always built), `wgpu` / `wgpu:N` (Vulkan, Metal or DX12 through burn's
//! wgpu backend; cargo feature `wgpu`) and `cuda` / `cuda:N` (cargo feature `cuda`).
//!
//! The default build is CPU-only: a GPU backend is a cargo feature, and naming a device whose
//! backend this build lacks is an error that says which feature to build with, not a panic.
//! The fused CPU kernels (`layers::fused`, `layers::fused_train`) run on `cpu` only; every
//! other device runs burn's own ops ([`is_cpu`] is the one test for it).

use std::fmt;
use std::str::FromStr;

use burn::tensor::Device;

use crate::error::{ModelError, Result};

/// A device named on the command line (`cpu`, `wgpu`, `wgpu:1`, `cuda:0`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DeviceSpec {
    /// The CPU backend (burn-flex), with the fused kernels.
    #[default]
    Cpu,
    /// A wgpu adapter: `None` is wgpu's own choice (a high-power GPU first; the environment
    /// variable `CUBECL_WGPU_DEFAULT_DEVICE` overrides it), `Some(n)` the `n`-th adapter of
    /// every one wgpu lists (software drivers such as lavapipe included).
    Wgpu(Option<usize>),
    /// The CUDA device with this index.
    Cuda(usize),
}

impl DeviceSpec {
    /// The backend's name as the command line spells it (`cpu`, `wgpu`, `cuda`).
    pub fn backend(&self) -> &'static str {
        match self {
            DeviceSpec::Cpu => "cpu",
            DeviceSpec::Wgpu(_) => "wgpu",
            DeviceSpec::Cuda(_) => "cuda",
        }
    }

    /// Whether this is the CPU backend (the fused kernels and the thread split apply).
    pub fn is_cpu(&self) -> bool {
        *self == DeviceSpec::Cpu
    }

    /// The backends this build can run, in the order the help text lists them.
    pub fn built() -> Vec<&'static str> {
        let mut out = vec!["cpu"];
        if cfg!(feature = "wgpu") {
            out.push("wgpu");
        }
        if cfg!(feature = "cuda") {
            out.push("cuda");
        }
        out
    }

    /// The burn device (without autodiff; training adds it). Errors when this build lacks the
    /// backend, or when the adapter or card asked for is not there.
    pub fn device(&self) -> Result<Device> {
        match *self {
            DeviceSpec::Cpu => Ok(Device::flex()),
            DeviceSpec::Wgpu(index) => wgpu_device(self, index),
            DeviceSpec::Cuda(index) => cuda_device(self, index),
        }
    }
}

fn not_built(spec: &DeviceSpec) -> ModelError {
    let feature = spec.backend();
    ModelError::Device {
        spec: spec.to_string(),
        message: format!(
            "this build has no {feature} backend (built: {}); build with `--features {feature}` \
             (README: \"Training on a GPU\")",
            DeviceSpec::built().join(", ")
        ),
    }
}

#[cfg(feature = "wgpu")]
fn wgpu_device(spec: &DeviceSpec, index: Option<usize>) -> Result<Device> {
    use burn::tensor::{DeviceKind, DeviceType};
    // Listing the adapters first turns "no driver" into an error instead of a panic inside the
    // runtime on the first tensor.
    let adapters = Device::enumerate(DeviceType::Wgpu).into_vec();
    let missing = |message: String| ModelError::Device {
        spec: spec.to_string(),
        message,
    };
    if adapters.is_empty() {
        return Err(missing(
            "wgpu finds no adapter (no Vulkan, Metal or DX12 driver; on Linux without a GPU, \
             Mesa's lavapipe: the Debian package mesa-vulkan-drivers)"
                .into(),
        ));
    }
    match index {
        None => Ok(Device::wgpu(DeviceKind::DefaultDevice)),
        Some(i) => {
            let n = adapters.len();
            adapters
                .into_iter()
                .nth(i)
                .ok_or_else(|| missing(format!("adapter {i} asked for, wgpu lists {n} (0..{n})")))
        }
    }
}

#[cfg(not(feature = "wgpu"))]
fn wgpu_device(spec: &DeviceSpec, _index: Option<usize>) -> Result<Device> {
    Err(not_built(spec))
}

#[cfg(feature = "cuda")]
fn cuda_device(spec: &DeviceSpec, index: usize) -> Result<Device> {
    use burn::tensor::DeviceType;
    let n = Device::enumerate(DeviceType::Cuda).len();
    if index >= n {
        return Err(ModelError::Device {
            spec: spec.to_string(),
            message: format!("CUDA device {index} asked for, {n} found"),
        });
    }
    Ok(Device::cuda(index))
}

#[cfg(not(feature = "cuda"))]
fn cuda_device(spec: &DeviceSpec, _index: usize) -> Result<Device> {
    Err(not_built(spec))
}

impl fmt::Display for DeviceSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            DeviceSpec::Cpu => f.write_str("cpu"),
            DeviceSpec::Wgpu(None) => f.write_str("wgpu"),
            DeviceSpec::Wgpu(Some(i)) => write!(f, "wgpu:{i}"),
            DeviceSpec::Cuda(i) => write!(f, "cuda:{i}"),
        }
    }
}

impl FromStr for DeviceSpec {
    type Err = ModelError;

    /// `cpu`, `wgpu`, `wgpu:N`, `cuda` (= `cuda:0`) or `cuda:N`, case-insensitive. Several
    /// devices (`cuda:0,cuda:1`) are refused with the reason: data-parallel training over
    /// several GPUs is not wired (ARCHITECTURE.md, "Devices").
    fn from_str(s: &str) -> Result<Self> {
        let given = s.trim().to_ascii_lowercase();
        let bad = |message: String| ModelError::Device {
            spec: s.to_string(),
            message,
        };
        if given.contains(',') {
            return Err(bad(
                "one device at a time: training across several GPUs (burn's data-parallel \
                 support needs the CUDA backend, which does not build here) is not wired; see \
                 ARCHITECTURE.md, \"Devices\""
                    .into(),
            ));
        }
        let (name, index) = match given.split_once(':') {
            Some((name, i)) => {
                let i: usize = i
                    .parse()
                    .map_err(|_| bad(format!("`{i}` is not a device index (0, 1, ...)")))?;
                (name, Some(i))
            }
            None => (given.as_str(), None),
        };
        match (name, index) {
            ("cpu", None) => Ok(DeviceSpec::Cpu),
            ("cpu", Some(_)) => Err(bad(
                "the CPU backend has no index (threads: --threads)".into()
            )),
            ("wgpu", i) => Ok(DeviceSpec::Wgpu(i)),
            ("cuda", i) => Ok(DeviceSpec::Cuda(i.unwrap_or(0))),
            _ => Err(bad(format!(
                "unknown device `{name}`: cpu, wgpu[:N] or cuda[:N] (this build runs: {})",
                DeviceSpec::built().join(", ")
            ))),
        }
    }
}

impl serde::Serialize for DeviceSpec {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

impl<'de> serde::Deserialize<'de> for DeviceSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let text = String::deserialize(d)?;
        text.parse().map_err(serde::de::Error::custom)
    }
}

/// Whether `device` is the CPU backend (burn-flex), with or without autodiff: where the fused
/// kernels apply and the work is split across the cores.
pub fn is_cpu(device: &Device) -> bool {
    use burn::backend::DispatchDevice;
    // Asked for every fused-kernel input: a match, no clone of the device.
    match device.as_dispatch() {
        DispatchDevice::Flex(_) => true,
        DispatchDevice::Autodiff(inner) => matches!(**inner, DispatchDevice::Flex(_)),
        #[allow(unreachable_patterns)] // the CPU-only build has no other variant
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_parse_and_print_back() {
        for (text, spec) in [
            ("cpu", DeviceSpec::Cpu),
            ("CPU", DeviceSpec::Cpu),
            ("wgpu", DeviceSpec::Wgpu(None)),
            ("wgpu:2", DeviceSpec::Wgpu(Some(2))),
            ("cuda", DeviceSpec::Cuda(0)),
            (" cuda:1 ", DeviceSpec::Cuda(1)),
        ] {
            let got: DeviceSpec = text.parse().unwrap();
            assert_eq!(got, spec, "{text}");
            assert_eq!(got.to_string().parse::<DeviceSpec>().unwrap(), spec);
        }
        assert_eq!(DeviceSpec::default().to_string(), "cpu");
        let json = serde_json::to_string(&DeviceSpec::Wgpu(Some(1))).unwrap();
        assert_eq!(json, r#""wgpu:1""#);
        assert_eq!(
            serde_json::from_str::<DeviceSpec>(&json).unwrap(),
            DeviceSpec::Wgpu(Some(1))
        );
        assert!(serde_json::from_str::<DeviceSpec>(r#""tpu""#).is_err());
    }

    #[test]
    fn bad_names_are_refused_with_the_reason() {
        for (text, says) in [
            ("gpu", "unknown device `gpu`"),
            ("wgpu:x", "`x` is not a device index"),
            ("cuda:-1", "`-1` is not a device index"),
            ("cpu:0", "has no index"),
            ("cuda:0,cuda:1", "one device at a time"),
            ("", "unknown device"),
        ] {
            let e = text.parse::<DeviceSpec>().unwrap_err();
            assert!(
                matches!(&e, ModelError::Device { spec, .. } if spec == text),
                "{text}: {e}"
            );
            assert!(e.to_string().contains(says), "{text}: {e}");
        }
    }

    #[test]
    fn cpu_is_the_flex_backend() {
        let d = DeviceSpec::Cpu.device().unwrap();
        assert!(is_cpu(&d));
        assert!(is_cpu(&d.autodiff()));
        assert!(DeviceSpec::Cpu.is_cpu() && !DeviceSpec::Wgpu(None).is_cpu());
    }

    #[cfg(not(feature = "wgpu"))]
    #[test]
    fn a_backend_not_built_names_the_feature() {
        let e = DeviceSpec::Wgpu(None).device().unwrap_err();
        assert!(e.to_string().contains("--features wgpu"), "{e}");
    }

    #[cfg(not(feature = "cuda"))]
    #[test]
    fn cuda_not_built_names_the_feature() {
        let e = DeviceSpec::Cuda(0).device().unwrap_err();
        assert!(e.to_string().contains("--features cuda"), "{e}");
    }
}
