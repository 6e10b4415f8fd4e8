//! Unit tests of `src/render/image.rs`.

use neuromorph::render::image::*;

#[test]
fn stacking_pads_and_png_round_trips() {
    let mut a = Image::filled(2, 3, [10, 20, 30]);
    a.set_pixel(1, 2, [1, 2, 3]);
    let b = Image::filled(3, 1, [200, 0, 0]);
    let s = Image::hstack_with(&[a.clone(), b.clone()], 1, [9, 9, 9]);
    assert_eq!((s.width(), s.height()), (6, 3));
    assert_eq!(s.pixel(1, 2), Some([1, 2, 3]));
    assert_eq!(s.pixel(2, 0), Some([9, 9, 9]));
    assert_eq!(s.pixel(3, 0), Some([200, 0, 0]));
    assert_eq!(s.pixel(3, 1), Some([9, 9, 9]));
    let v = Image::vstack_with(&[a, b], 0, [0, 0, 0]);
    assert_eq!((v.width(), v.height()), (3, 4));
    assert_eq!(v.pixel(2, 3), Some([200, 0, 0]));

    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.png");
    s.write_png(&path).unwrap();
    let decoder = png::Decoder::new(std::fs::File::open(&path).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert_eq!((info.width, info.height, info.color_type), (6, 3, png::ColorType::Rgb));
    assert_eq!(&buf[..info.buffer_size()], s.data());
}

#[test]
fn downsample_averages_blocks() {
    let mut a = Image::filled(4, 2, [0, 0, 0]);
    a.set_pixel(0, 0, [255, 255, 255]);
    a.set_pixel(1, 1, [255, 255, 255]);
    let d = a.downsample(2);
    assert_eq!((d.width(), d.height()), (2, 1));
    assert_eq!(d.pixel(0, 0), Some([128, 128, 128]));
    assert_eq!(d.pixel(1, 0), Some([0, 0, 0]));
}
