//! Unit tests of `src/infer/device.rs`.

use neuromorph::infer::device::*;

#[test]
fn parses_the_names_of_the_command_line() {
    assert_eq!("cpu".parse(), Ok(DeviceSpec::Cpu));
    assert_eq!("cuda".parse(), Ok(DeviceSpec::Cuda(0)));
    assert_eq!("cuda:1".parse(), Ok(DeviceSpec::Cuda(1)));
    for bad in ["gpu", "cuda:", "cuda:x", "CPU"] {
        assert!(bad.parse::<DeviceSpec>().is_err(), "{bad}");
    }
    assert_eq!(DeviceSpec::Cuda(2).to_string().parse(), Ok(DeviceSpec::Cuda(2)));
    assert!(matches!(DeviceSpec::Cpu.open(), Ok(candle_core::Device::Cpu)));
}
