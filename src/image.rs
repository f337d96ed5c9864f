//! The project's one image type: 8-bit sRGB RGBA pixels, rows top to
//! bottom, and its PNG reader and writer. The GPU renderer reads its targets
//! back into it ([`crate::render`]), the CPU preview draws into it
//! ([`crate::preview`]), and snapshot tests compare it. Writes are atomic
//! (temp file, then rename).

use std::path::{Path, PathBuf};

/// Errors of reading or writing an image; each names the file.
#[derive(Debug, thiserror::Error)]
pub enum ImageError {
    #[error("{path}: {error}")]
    Io { path: PathBuf, error: std::io::Error },
    #[error("{path}: {msg}")]
    Png { path: PathBuf, msg: String },
    /// Pixels that cannot form a PNG (empty or inconsistent sizes).
    #[error("PNG encoding: {0}")]
    Encode(String),
}

/// An RGBA8 image (sRGB), rows top to bottom.
#[derive(Debug, Clone, PartialEq)]
pub struct Image {
    pub width: u32,
    pub height: u32,
    pub rgba: Vec<u8>,
}

impl Image {
    /// An opaque image from RGB bytes (alpha 255).
    pub fn from_rgb(width: u32, height: u32, rgb: &[u8]) -> Image {
        Image { width, height, rgba: rgb.chunks(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect() }
    }

    /// The pixel at (x, y), RGBA.
    pub fn pixel(&self, x: u32, y: u32) -> [u8; 4] {
        let i = 4 * (y as usize * self.width as usize + x as usize);
        [self.rgba[i], self.rgba[i + 1], self.rgba[i + 2], self.rgba[i + 3]]
    }

    /// Images placed left to right (shorter ones padded with opaque white).
    pub fn side_by_side(images: &[Image]) -> Image {
        let width: u32 = images.iter().map(|i| i.width).sum();
        let height = images.iter().map(|i| i.height).max().unwrap_or(0);
        let mut rgba = vec![255u8; 4 * width as usize * height as usize];
        let mut x0 = 0usize;
        for im in images {
            for y in 0..im.height as usize {
                let src = &im.rgba[4 * y * im.width as usize..4 * (y + 1) * im.width as usize];
                let at = 4 * (y * width as usize + x0);
                rgba[at..at + src.len()].copy_from_slice(src);
            }
            x0 += im.width as usize;
        }
        Image { width, height, rgba }
    }

    /// PNG bytes (RGBA, 8 bits).
    pub fn to_png(&self) -> Result<Vec<u8>, ImageError> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width, self.height);
            enc.set_color(png::ColorType::Rgba);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc.write_header().map_err(|e| ImageError::Encode(e.to_string()))?;
            w.write_image_data(&self.rgba).map_err(|e| ImageError::Encode(e.to_string()))?;
        }
        Ok(out)
    }

    /// Writes a PNG atomically.
    pub fn write_png(&self, path: &Path) -> Result<(), ImageError> {
        let bytes = self.to_png()?;
        crate::io::write_bytes_atomic(path, &bytes).map_err(|error| ImageError::Io { path: path.to_owned(), error })
    }

    /// Reads an RGBA or RGB 8-bit PNG.
    pub fn read_png(path: &Path) -> Result<Image, ImageError> {
        let png_err = |e: png::DecodingError| ImageError::Png { path: path.to_owned(), msg: e.to_string() };
        let file = std::fs::File::open(path).map_err(|error| ImageError::Io { path: path.to_owned(), error })?;
        let mut decoder = png::Decoder::new(std::io::BufReader::new(file));
        decoder.set_transformations(png::Transformations::EXPAND);
        let mut reader = decoder.read_info().map_err(png_err)?;
        let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
        let info = reader.next_frame(&mut buf).map_err(png_err)?;
        let (w, h) = (info.width, info.height);
        let rgba = match info.color_type {
            png::ColorType::Rgba => buf[..(w * h * 4) as usize].to_vec(),
            png::ColorType::Rgb => Image::from_rgb(w, h, &buf[..(w * h * 3) as usize]).rgba,
            other => return Err(ImageError::Png { path: path.to_owned(), msg: format!("unsupported PNG colour type {other:?}") }),
        };
        Ok(Image { width: w, height: h, rgba })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_round_trip_and_side_by_side() {
        let a = Image::from_rgb(2, 1, &[1, 2, 3, 4, 5, 6]);
        let b = Image { width: 1, height: 2, rgba: vec![7, 8, 9, 10, 11, 12, 13, 14] };
        let s = Image::side_by_side(&[a.clone(), b]);
        assert_eq!((s.width, s.height), (3, 2));
        assert_eq!(s.pixel(1, 0), [4, 5, 6, 255]);
        assert_eq!(s.pixel(2, 1), [11, 12, 13, 14]);
        assert_eq!(s.pixel(0, 1), [255; 4], "padding is opaque white");
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.png");
        s.write_png(&p).unwrap();
        assert_eq!(Image::read_png(&p).unwrap(), s);
        let bad = dir.path().join("bad.png");
        std::fs::write(&bad, b"not a png").unwrap();
        let e = Image::read_png(&bad).unwrap_err().to_string();
        assert!(e.starts_with(&bad.display().to_string()), "{e}");
    }
}
