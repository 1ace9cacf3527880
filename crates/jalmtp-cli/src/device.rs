//! `--device` (and, for the commands that train, `--parts`): the flags every subcommand that
//! runs the network shares, flattened into its arguments.

use jalmtp_model::DeviceSpec;

/// Where the network runs.
#[derive(Debug, Clone, clap::Args)]
pub struct DeviceArgs {
    /// Device the network runs on: `cpu` (burn-flex with the fused CPU kernels), `wgpu` or
    /// `wgpu:N` (the N-th adapter wgpu lists: Vulkan, Metal, DX12; a build with `--features
    /// wgpu`), `cuda` or `cuda:N` (`--features cuda`). A checkpoint trained on one device
    /// loads on any other.
    #[arg(long, default_value = "cpu", value_name = "DEVICE")]
    pub device: DeviceSpec,
}

/// Where the network trains, and how each batch is split.
#[derive(Debug, Clone, clap::Args)]
pub struct TrainDeviceArgs {
    /// The device.
    #[command(flatten)]
    pub device: DeviceArgs,
    /// Parts each training batch is split into, one autodiff graph each, run side by side
    /// (default: the config's `training.parts`, else one per thread on the CPU and 1 on a
    /// GPU). The weights depend on this number, never on the thread count; the run's
    /// `config.json` records it and `--resume` keeps it.
    #[arg(long, value_name = "N")]
    pub parts: Option<usize>,
}

impl TrainDeviceArgs {
    /// The device named.
    pub fn spec(&self) -> DeviceSpec {
        self.device.device
    }

    /// `--parts`, checked (>= 1).
    pub fn parts(&self) -> anyhow::Result<Option<usize>> {
        match self.parts {
            Some(0) => anyhow::bail!("--parts must be >= 1"),
            p => Ok(p),
        }
    }
}
