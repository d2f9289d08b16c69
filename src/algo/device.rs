//! The burn backend a run computes on, and opening its device.

use burn::prelude::*;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum DeviceKind {
    /// burn's flex CPU backend (the maintained successor of ndarray; fastest here, see bench).
    Flex,
    /// burn's ndarray CPU backend, which burn deprecates for flex (needs the `ndarray` cargo
    /// feature: it adds ~5 minutes to a clean build).
    Ndarray,
    /// burn's wgpu backend on the default adapter (needs the `wgpu` cargo feature; without a GPU,
    /// Mesa's lavapipe: `apt-get install mesa-vulkan-drivers`).
    Wgpu,
}

#[derive(Debug, thiserror::Error)]
#[error("device {device}: {problem}")]
pub struct DeviceError {
    device: &'static str,
    problem: String,
}

impl DeviceKind {
    pub fn name(&self) -> &'static str {
        match self {
            DeviceKind::Flex => "flex",
            DeviceKind::Ndarray => "ndarray",
            DeviceKind::Wgpu => "wgpu",
        }
    }

    /// Whether this binary has the backend.
    pub fn compiled_in(&self) -> bool {
        match self {
            DeviceKind::Flex => true,
            DeviceKind::Ndarray => cfg!(feature = "ndarray"),
            DeviceKind::Wgpu => cfg!(feature = "wgpu"),
        }
    }

    /// How to get a binary that has the backend.
    pub fn how_to_build(&self) -> String {
        format!("rebuild with `cargo build --release --features {}`", self.name())
    }

    /// The device, after checking that it computes: a binary without the backend or a machine
    /// without a wgpu adapter is an error that says so.
    pub fn open(&self) -> Result<Device, DeviceError> {
        let error = |problem: String| DeviceError {
            device: self.name(),
            problem,
        };
        match self {
            DeviceKind::Flex => Ok(Device::flex()),
            #[cfg(feature = "ndarray")]
            #[allow(deprecated)]
            DeviceKind::Ndarray => Ok(Device::ndarray()),
            #[cfg(not(feature = "ndarray"))]
            DeviceKind::Ndarray => Err(error(format!(
                "this binary was built without it: {}",
                self.how_to_build()
            ))),
            #[cfg(feature = "wgpu")]
            DeviceKind::Wgpu => {
                let device = Device::wgpu(burn::tensor::DeviceKind::DefaultDevice);
                probe(&device).map(|()| device).map_err(|reason| {
                    error(format!(
                        "no working wgpu adapter ({reason}); on a machine without a GPU, install \
                         Mesa's software Vulkan driver: apt-get install mesa-vulkan-drivers"
                    ))
                })
            }
            #[cfg(not(feature = "wgpu"))]
            DeviceKind::Wgpu => Err(error(format!(
                "this binary was built without it: {}",
                self.how_to_build()
            ))),
        }
    }
}

/// Computes 1 + 2 on the device; wgpu reports a missing adapter by panicking, caught here.
#[cfg(feature = "wgpu")]
fn probe(device: &Device) -> Result<(), String> {
    let quiet = std::panic::take_hook();
    std::panic::set_hook(Box::new(|_| {}));
    let result = std::panic::catch_unwind(|| {
        (Tensor::<1>::from_floats([1.0], device) + 2.0)
            .into_data()
            .try_into_vec::<f32>()
            .map_err(|e| format!("{e:?}"))
    });
    std::panic::set_hook(quiet);
    match result {
        Ok(Ok(values)) if values == [3.0] => Ok(()),
        Ok(Ok(values)) => Err(format!("1 + 2 gave {values:?}")),
        Ok(Err(e)) => Err(e),
        Err(panic) => Err(panic
            .downcast_ref::<String>()
            .cloned()
            .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_else(|| "it panicked".into())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cpu_backends_open_where_compiled_in() {
        assert!(DeviceKind::Flex.open().is_ok());
        assert_eq!(DeviceKind::Ndarray.open().is_ok(), cfg!(feature = "ndarray"));
    }

    #[test]
    #[cfg(not(feature = "ndarray"))]
    fn ndarray_in_a_binary_without_it_says_how_to_get_it() {
        let err = DeviceKind::Ndarray.open().unwrap_err().to_string();
        assert!(err.contains("ndarray") && err.contains("--features ndarray"), "{err}");
    }

    #[test]
    #[cfg(not(feature = "wgpu"))]
    fn wgpu_in_a_binary_without_it_says_how_to_get_it() {
        let err = DeviceKind::Wgpu.open().unwrap_err().to_string();
        assert!(err.contains("wgpu") && err.contains("--features wgpu"), "{err}");
        let config = crate::algo::TrainConfig {
            device: DeviceKind::Wgpu,
            ..Default::default()
        };
        let err = config.validate().unwrap_err().to_string();
        assert!(err.contains("train.device") && err.contains("--features wgpu"), "{err}");
    }
}
