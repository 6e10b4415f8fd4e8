//! The tensor device a command or a pipeline asks for, parsed once at the edge (`--device`) and
//! handed to every stage that builds tensors or networks.

use std::fmt;
use std::str::FromStr;

/// A tensor device by name: `cpu`, `cuda` (GPU 0) or `cuda:N`. CUDA needs a build with the
/// `cuda` cargo feature; otherwise opening it reports that candle was built without CUDA.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash)]
pub enum DeviceSpec {
    /// The CPU.
    #[default]
    Cpu,
    /// CUDA GPU number N.
    Cuda(usize),
}

impl DeviceSpec {
    /// The candle device (allocates a CUDA context for a GPU). A device that cannot be opened
    /// is one line naming it and the cause (candle's error would carry its backtrace along).
    pub fn open(self) -> candle_core::Result<candle_core::Device> {
        match self {
            Self::Cpu => Ok(candle_core::Device::Cpu),
            Self::Cuda(n) => candle_core::Device::new_cuda(n).map_err(|e| {
                let cause = match e {
                    candle_core::Error::WithBacktrace { inner, .. } => inner.to_string(),
                    e => e.to_string(),
                };
                candle_core::Error::Msg(format!("cannot open {self}: {cause}"))
            }),
        }
    }
}

impl FromStr for DeviceSpec {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let bad = || format!("unknown device {s:?} (cpu, cuda or cuda:N)");
        match s {
            "cpu" => Ok(Self::Cpu),
            "cuda" => Ok(Self::Cuda(0)),
            _ => s.strip_prefix("cuda:").and_then(|n| n.parse().ok()).map(Self::Cuda).ok_or_else(bad),
        }
    }
}

impl fmt::Display for DeviceSpec {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Cpu => f.write_str("cpu"),
            Self::Cuda(n) => write!(f, "cuda:{n}"),
        }
    }
}
