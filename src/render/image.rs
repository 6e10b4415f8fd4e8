//! An 8-bit RGB raster image with PNG output and side-by-side composition.

use std::io::Write;
use std::path::Path;

use super::RenderError;

/// An RGB image, rows top to bottom, 3 bytes per pixel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Image {
    width: u32,
    height: u32,
    data: Vec<u8>,
}

impl Image {
    /// An image filled with one colour.
    pub fn filled(width: u32, height: u32, color: [u8; 3]) -> Self {
        let n = width as usize * height as usize;
        let mut data = Vec::with_capacity(3 * n);
        for _ in 0..n {
            data.extend_from_slice(&color);
        }
        Self { width, height, data }
    }

    /// Width in pixels.
    pub fn width(&self) -> u32 {
        self.width
    }
    /// Height in pixels.
    pub fn height(&self) -> u32 {
        self.height
    }
    /// Raw RGB bytes, `(height, width, 3)` row-major.
    pub fn data(&self) -> &[u8] {
        &self.data
    }

    /// Pixel at column `x`, row `y` (`None` outside the image).
    pub fn pixel(&self, x: u32, y: u32) -> Option<[u8; 3]> {
        (x < self.width && y < self.height).then(|| {
            let i = 3 * (y as usize * self.width as usize + x as usize);
            [self.data[i], self.data[i + 1], self.data[i + 2]]
        })
    }

    /// Sets a pixel (ignored outside the image).
    pub fn set_pixel(&mut self, x: u32, y: u32, c: [u8; 3]) {
        if x < self.width && y < self.height {
            let i = 3 * (y as usize * self.width as usize + x as usize);
            self.data[i..i + 3].copy_from_slice(&c);
        }
    }

    /// Fraction of pixels whose colour differs from `color` (e.g. the background).
    pub fn fraction_not(&self, color: [u8; 3]) -> f64 {
        let n = (self.width as usize * self.height as usize).max(1);
        self.data.chunks_exact(3).filter(|p| *p != color).count() as f64 / n as f64
    }

    /// Places images left to right, top-aligned, separated by `gap` pixels, padding with `fill`.
    pub fn hstack_with(images: &[Image], gap: u32, fill: [u8; 3]) -> Image {
        let height = images.iter().map(|i| i.height).max().unwrap_or(0);
        let width = images.iter().map(|i| i.width).sum::<u32>() + gap * (images.len().saturating_sub(1) as u32);
        let mut out = Image::filled(width, height, fill);
        let mut x0 = 0usize;
        for img in images {
            for y in 0..img.height as usize {
                let src = &img.data[3 * y * img.width as usize..3 * (y + 1) * img.width as usize];
                let dst = 3 * (y * width as usize + x0);
                out.data[dst..dst + src.len()].copy_from_slice(src);
            }
            x0 += (img.width + gap) as usize;
        }
        out
    }

    /// Places images left to right (a strip of frames), no gap, padding shorter ones with white.
    pub fn hstack(images: &[Image]) -> Image {
        Self::hstack_with(images, 0, [255, 255, 255])
    }

    /// Places images top to bottom, left-aligned, separated by `gap` pixels, padding with `fill`.
    pub fn vstack_with(images: &[Image], gap: u32, fill: [u8; 3]) -> Image {
        let width = images.iter().map(|i| i.width).max().unwrap_or(0);
        let height = images.iter().map(|i| i.height).sum::<u32>() + gap * (images.len().saturating_sub(1) as u32);
        let mut out = Image::filled(width, height, fill);
        let mut y0 = 0usize;
        for img in images {
            for y in 0..img.height as usize {
                let src = &img.data[3 * y * img.width as usize..3 * (y + 1) * img.width as usize];
                let dst = 3 * ((y0 + y) * width as usize);
                out.data[dst..dst + src.len()].copy_from_slice(src);
            }
            y0 += (img.height + gap) as usize;
        }
        out
    }

    /// Box-filter downsampling by an integer factor (anti-aliasing of a supersampled render).
    pub fn downsample(&self, factor: u32) -> Image {
        if factor <= 1 {
            return self.clone();
        }
        let (w, h) = (self.width / factor, self.height / factor);
        let mut out = Image::filled(w, h, [0, 0, 0]);
        let n = factor * factor;
        for y in 0..h {
            for x in 0..w {
                let mut acc = [0u32; 3];
                for dy in 0..factor {
                    for dx in 0..factor {
                        let i = 3 * ((y * factor + dy) as usize * self.width as usize + (x * factor + dx) as usize);
                        for (k, a) in acc.iter_mut().enumerate() {
                            *a += self.data[i + k] as u32;
                        }
                    }
                }
                out.set_pixel(x, y, acc.map(|a| ((a + n / 2) / n) as u8));
            }
        }
        out
    }

    /// Encodes as an 8-bit RGB PNG into `w`.
    pub fn encode_png<W: Write>(&self, w: W) -> Result<(), png::EncodingError> {
        let mut enc = png::Encoder::new(w, self.width.max(1), self.height.max(1));
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut writer = enc.write_header()?;
        if self.width == 0 || self.height == 0 {
            writer.write_image_data(&[255, 255, 255])?;
        } else {
            writer.write_image_data(&self.data)?;
        }
        writer.finish()
    }

    /// The PNG file bytes (e.g. for embedding as base64 in an HTML report).
    pub fn to_png_bytes(&self) -> Result<Vec<u8>, RenderError> {
        let mut out = Vec::new();
        self.encode_png(&mut out).map_err(|e| RenderError::Png(e.to_string()))?;
        Ok(out)
    }

    /// Writes a PNG file atomically.
    pub fn write_png(&self, path: &Path) -> Result<(), RenderError> {
        crate::atomic::write_atomic_with(path, |w| self.encode_png(w).map_err(std::io::Error::other))
            .map_err(|source| RenderError::Io { path: path.to_path_buf(), source })
    }
}
