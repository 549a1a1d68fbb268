//! Device selection: CUDA when libtorch sees a GPU, otherwise the CPU (issue #4, §1).

use tch::{Cuda, Device};

/// The device networks run on by default: the first CUDA GPU when libtorch was built with
/// CUDA and sees one, otherwise the CPU.
///
/// With the lean CPU install of `scripts/setup-libtorch.sh` this is always [`Device::Cpu`];
/// `--full` installs the CUDA libraries, and the crate's `build.rs` then links libtorch_cuda.
pub fn default_device() -> Device {
    device_for(Cuda::is_available())
}

/// The device to use given whether CUDA is available (split out to test both branches).
pub fn device_for(cuda_available: bool) -> Device {
    if cuda_available {
        Device::Cuda(0)
    } else {
        Device::Cpu
    }
}

/// A short human-readable name of a device, for logs and benchmark tables.
pub fn device_name(device: Device) -> String {
    match device {
        Device::Cpu => "cpu".to_string(),
        Device::Cuda(i) => format!("cuda:{i}"),
        Device::Mps => "mps".to_string(),
        Device::Vulkan => "vulkan".to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tch::{Kind, Tensor};

    #[test]
    fn test_device_choice() {
        assert_eq!(device_for(false), Device::Cpu);
        assert_eq!(device_for(true), Device::Cuda(0));
        // Whatever this machine has, the default is one of the two and is usable.
        let device = default_device();
        assert!(matches!(device, Device::Cpu | Device::Cuda(0)));
        let t = Tensor::ones([2], (Kind::Float, device));
        assert_eq!(t.sum(Kind::Float).double_value(&[]), 2.0);
    }

    /// libtorch is linked and runs: a 3x3 convolution of a ramp, checked against sums by hand.
    #[test]
    fn test_conv_runs_on_cpu() {
        // input[y, x] = x on a 1x1x4x5 image, kernel of ones, no padding:
        // out[y, x] = 3 * (x + (x+1) + (x+2)) = 9x + 9.
        let input = Tensor::arange(5, (Kind::Float, Device::Cpu)).repeat([1, 1, 4, 1]);
        let weight = Tensor::ones([1, 1, 3, 3], (Kind::Float, Device::Cpu));
        let out = input.conv2d(&weight, None::<Tensor>, [1, 1], [0, 0], [1, 1], 1);
        assert_eq!(out.size(), [1, 1, 2, 3]);
        let got: Vec<f32> = out.flatten(0, -1).try_into().unwrap();
        assert_eq!(got, [9.0, 18.0, 27.0, 9.0, 18.0, 27.0]);
    }
}
