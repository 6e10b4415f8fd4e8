//! Unit tests of `src/report/colormap.rs`.

use neuromorph::report::colormap::*;

#[test]
fn ends_and_hex() {
    assert_eq!(viridis(0.0), Rgb(0x44, 0x01, 0x54));
    assert_eq!(viridis(1.0), Rgb(0xfd, 0xe7, 0x25));
    assert_eq!(viridis(2.0), viridis(1.0));
    assert_eq!(viridis(f64::NAN), viridis(0.0));
    assert_eq!(Rgb(255, 0, 16).hex(), "#ff0010");
    assert_eq!(Rgb(200, 100, 0).scaled(0.5), Rgb(100, 50, 0));
}
