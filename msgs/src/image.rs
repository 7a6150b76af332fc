//! Owned pixel buffers for the encodings navid uses, with the checks a `sensor_msgs/Image` from
//! the outside needs (row stride, buffer length, byte order), and decoding of CompressedImage.

use crate::sensor_msgs::{CompressedImage, Image};
use crate::std_msgs::Header;

/// Pixel encodings navid reads and writes (names as in `sensor_msgs/image_encodings.hpp`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PixelEncoding {
    Rgb8,
    Bgr8,
    Mono8,
    /// One `f32` per pixel; navid uses it for depth in metres.
    Float32,
}

impl PixelEncoding {
    pub fn parse(name: &str) -> Result<Self, ImageError> {
        match name {
            "rgb8" => Ok(Self::Rgb8),
            "bgr8" => Ok(Self::Bgr8),
            "mono8" | "8UC1" => Ok(Self::Mono8),
            "32FC1" => Ok(Self::Float32),
            other => Err(ImageError::UnsupportedEncoding(other.to_string())),
        }
    }
    pub fn as_str(self) -> &'static str {
        match self {
            Self::Rgb8 => "rgb8",
            Self::Bgr8 => "bgr8",
            Self::Mono8 => "mono8",
            Self::Float32 => "32FC1",
        }
    }
    pub fn bytes_per_pixel(self) -> usize {
        match self {
            Self::Rgb8 | Self::Bgr8 => 3,
            Self::Mono8 => 1,
            Self::Float32 => 4,
        }
    }
}

#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum ImageError {
    #[error("unsupported image encoding '{0}' (navid reads rgb8, bgr8, mono8, 32FC1)")]
    UnsupportedEncoding(String),
    #[error("image row step {step} is smaller than width {width} x {bpp} bytes per pixel")]
    StepTooSmall { step: u32, width: u32, bpp: usize },
    #[error("image data has {actual} bytes, but {height} rows of step {step} need {needed}")]
    DataTooShort { actual: usize, needed: usize, height: u32, step: u32 },
    #[error("image of {width}x{height} is empty")]
    Empty { width: u32, height: u32 },
    #[error("pixel buffer has {actual} bytes, {expected} expected for its size and encoding")]
    BufferSize { actual: usize, expected: usize },
    #[error("compressed image format '{0}' is not jpeg or png")]
    UnsupportedCompression(String),
    #[error("could not decode {format} image: {reason}")]
    Decode { format: String, reason: String },
}

/// A tightly packed (no row padding) image in native byte order.
#[derive(Clone, Debug, PartialEq)]
pub struct PixelBuffer {
    pub width: u32,
    pub height: u32,
    pub encoding: PixelEncoding,
    pub data: Vec<u8>,
}

impl PixelBuffer {
    pub fn new(width: u32, height: u32, encoding: PixelEncoding, data: Vec<u8>) -> Result<Self, ImageError> {
        // Sizes come from messages: a product past usize cannot match any buffer.
        let expected = (width as usize)
            .checked_mul(height as usize)
            .and_then(|n| n.checked_mul(encoding.bytes_per_pixel()))
            .unwrap_or(usize::MAX);
        if data.len() != expected {
            return Err(ImageError::BufferSize { actual: data.len(), expected });
        }
        Ok(PixelBuffer { width, height, encoding, data })
    }

    /// A 32FC1 buffer from floats (row-major).
    pub fn from_f32(width: u32, height: u32, values: &[f32]) -> Result<Self, ImageError> {
        let data = values.iter().flat_map(|v| v.to_ne_bytes()).collect();
        Self::new(width, height, PixelEncoding::Float32, data)
    }

    /// The pixels as RGB triples (converting bgr8 and mono8), row-major.
    pub fn to_rgb8(&self) -> Result<Vec<u8>, ImageError> {
        match self.encoding {
            PixelEncoding::Rgb8 => Ok(self.data.clone()),
            PixelEncoding::Bgr8 => Ok(self.data.chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]).collect()),
            PixelEncoding::Mono8 => Ok(self.data.iter().flat_map(|&v| [v, v, v]).collect()),
            PixelEncoding::Float32 => Err(ImageError::UnsupportedEncoding("32FC1 as rgb8".into())),
        }
    }

    /// The pixels of a 32FC1 buffer as floats.
    pub fn to_f32(&self) -> Result<Vec<f32>, ImageError> {
        if self.encoding != PixelEncoding::Float32 {
            return Err(ImageError::UnsupportedEncoding(format!("{} as 32FC1", self.encoding.as_str())));
        }
        Ok(self.data.chunks_exact(4).map(|b| f32::from_ne_bytes([b[0], b[1], b[2], b[3]])).collect())
    }

    /// A `sensor_msgs/Image` carrying this buffer (little-endian, no row padding).
    pub fn to_image(&self, header: Header) -> Image {
        let mut data = self.data.clone();
        if cfg!(target_endian = "big") && self.encoding == PixelEncoding::Float32 {
            data.chunks_exact_mut(4).for_each(|c| c.reverse());
        }
        Image {
            header,
            height: self.height,
            width: self.width,
            encoding: self.encoding.as_str().to_string(),
            is_bigendian: 0,
            step: self.width * self.encoding.bytes_per_pixel() as u32,
            data,
        }
    }
}

impl Image {
    /// Validate and unpack into a tightly packed native-order buffer.
    pub fn to_pixel_buffer(&self) -> Result<PixelBuffer, ImageError> {
        let encoding = PixelEncoding::parse(&self.encoding)?;
        let bpp = encoding.bytes_per_pixel();
        if self.width == 0 || self.height == 0 {
            return Err(ImageError::Empty { width: self.width, height: self.height });
        }
        let row_bytes = self.width as usize * bpp;
        if (self.step as usize) < row_bytes {
            return Err(ImageError::StepTooSmall { step: self.step, width: self.width, bpp });
        }
        // The last row need only hold its pixels, not the full stride. Sizes are the message's
        // own: one that overflows cannot be held by any payload.
        let needed = (self.step as usize)
            .checked_mul(self.height as usize - 1)
            .and_then(|n| n.checked_add(row_bytes))
            .unwrap_or(usize::MAX);
        if self.data.len() < needed {
            return Err(ImageError::DataTooShort {
                actual: self.data.len(),
                needed,
                height: self.height,
                step: self.step,
            });
        }
        let mut data = Vec::with_capacity(row_bytes * self.height as usize);
        for row in 0..self.height as usize {
            let start = row * self.step as usize;
            data.extend_from_slice(&self.data[start..start + row_bytes]);
        }
        let swap =
            bpp > 1 && encoding == PixelEncoding::Float32 && ((self.is_bigendian != 0) != cfg!(target_endian = "big"));
        if swap {
            data.chunks_exact_mut(4).for_each(|c| c.reverse());
        }
        PixelBuffer::new(self.width, self.height, encoding, data)
    }
}

impl CompressedImage {
    /// Decode a JPEG or PNG payload to rgb8 (or mono8 for grey images).
    pub fn decode(&self) -> Result<PixelBuffer, ImageError> {
        let format = compression_of(&self.format)?;
        let decoded = ::image::load_from_memory_with_format(&self.data, format)
            .map_err(|e| ImageError::Decode { format: self.format.clone(), reason: e.to_string() })?;
        let (width, height) = (decoded.width(), decoded.height());
        match decoded {
            ::image::DynamicImage::ImageLuma8(grey) => {
                PixelBuffer::new(width, height, PixelEncoding::Mono8, grey.into_raw())
            }
            other => PixelBuffer::new(width, height, PixelEncoding::Rgb8, other.to_rgb8().into_raw()),
        }
    }
}

/// The codec named by a CompressedImage `format` (`jpeg`, `png`, or `rgb8; jpeg compressed bgr8`).
fn compression_of(format: &str) -> Result<::image::ImageFormat, ImageError> {
    let lower = format.to_ascii_lowercase();
    if lower.contains("jpeg") || lower.contains("jpg") {
        Ok(::image::ImageFormat::Jpeg)
    } else if lower.contains("png") {
        Ok(::image::ImageFormat::Png)
    } else {
        Err(ImageError::UnsupportedCompression(format.to_string()))
    }
}

/// Encode an rgb8 or mono8 buffer as a CompressedImage (`jpeg` with `quality`, or `png`).
pub fn compress(
    buffer: &PixelBuffer,
    header: Header,
    format: &str,
    quality: u8,
) -> Result<CompressedImage, ImageError> {
    let color = match buffer.encoding {
        PixelEncoding::Rgb8 => ::image::ExtendedColorType::Rgb8,
        PixelEncoding::Mono8 => ::image::ExtendedColorType::L8,
        other => return Err(ImageError::UnsupportedEncoding(format!("{} for compression", other.as_str()))),
    };
    let mut data = Vec::new();
    let err = |e: ::image::ImageError| ImageError::Decode { format: format.to_string(), reason: e.to_string() };
    match compression_of(format)? {
        ::image::ImageFormat::Jpeg => ::image::codecs::jpeg::JpegEncoder::new_with_quality(&mut data, quality)
            .encode(&buffer.data, buffer.width, buffer.height, color)
            .map_err(err)?,
        _ => ::image::ImageEncoder::write_image(
            ::image::codecs::png::PngEncoder::new(&mut data),
            &buffer.data,
            buffer.width,
            buffer.height,
            color,
        )
        .map_err(err)?,
    }
    Ok(CompressedImage { header, format: format.to_string(), data })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_whose_byte_counts_overflow_are_refused_not_wrapped() {
        let huge = Image {
            height: u32::MAX,
            width: u32::MAX,
            encoding: "32FC1".into(),
            step: u32::MAX,
            data: vec![0; 64],
            ..Image::default()
        };
        assert!(matches!(huge.to_pixel_buffer(), Err(ImageError::StepTooSmall { .. })));
        let tall = Image { width: 4, step: u32::MAX, ..huge };
        assert!(matches!(tall.to_pixel_buffer(), Err(ImageError::DataTooShort { .. })));
        let buffer = PixelBuffer::new(u32::MAX, u32::MAX, PixelEncoding::Float32, vec![0; 12]);
        assert!(matches!(buffer, Err(ImageError::BufferSize { expected: usize::MAX, .. })));
    }

    fn padded_rgb(width: u32, height: u32, pad: u32) -> Image {
        let step = width * 3 + pad;
        let mut data = vec![0xEE; (step * height) as usize];
        for y in 0..height {
            for x in 0..width {
                let i = (y * step + x * 3) as usize;
                data[i..i + 3].copy_from_slice(&[x as u8, y as u8, 7]);
            }
        }
        Image { height, width, encoding: "rgb8".into(), step, data, ..Image::default() }
    }

    #[test]
    fn strips_row_padding() {
        let buf = padded_rgb(4, 3, 5).to_pixel_buffer().unwrap();
        assert_eq!(buf.data.len(), 4 * 3 * 3);
        assert_eq!(&buf.data[(2 * 4 + 3) * 3..][..3], &[3, 2, 7]);
        assert!(!buf.data.contains(&0xEE));
    }

    #[test]
    fn rejects_bad_stride_and_short_data() {
        let mut img = padded_rgb(4, 3, 0);
        img.step = 11;
        assert_eq!(img.to_pixel_buffer(), Err(ImageError::StepTooSmall { step: 11, width: 4, bpp: 3 }));
        let mut img = padded_rgb(4, 3, 0);
        img.data.truncate(35);
        assert!(matches!(img.to_pixel_buffer(), Err(ImageError::DataTooShort { needed: 36, .. })));
        let mut img = padded_rgb(4, 3, 0);
        img.encoding = "yuv422".into();
        assert!(matches!(img.to_pixel_buffer(), Err(ImageError::UnsupportedEncoding(_))));
        assert!(matches!(
            Image { encoding: "rgb8".into(), ..Image::default() }.to_pixel_buffer(),
            Err(ImageError::Empty { .. })
        ));
    }

    #[test]
    fn bgr_and_mono_convert_to_rgb() {
        let bgr = PixelBuffer::new(1, 1, PixelEncoding::Bgr8, vec![1, 2, 3]).unwrap();
        assert_eq!(bgr.to_rgb8().unwrap(), vec![3, 2, 1]);
        let mono = PixelBuffer::new(2, 1, PixelEncoding::Mono8, vec![9, 4]).unwrap();
        assert_eq!(mono.to_rgb8().unwrap(), vec![9, 9, 9, 4, 4, 4]);
    }

    #[test]
    fn depth_round_trip_and_big_endian_input() {
        let depth = [1.5f32, f32::NAN, 0.25, 10.0];
        let img = PixelBuffer::from_f32(2, 2, &depth).unwrap().to_image(Header::default());
        assert_eq!(img.step, 8);
        let back = img.to_pixel_buffer().unwrap().to_f32().unwrap();
        assert_eq!(back[0], 1.5);
        assert!(back[1].is_nan());
        assert_eq!(back[3], 10.0);
        let mut be = img.clone();
        be.is_bigendian = 1;
        be.data = depth.iter().flat_map(|v| v.to_be_bytes()).collect();
        assert_eq!(be.to_pixel_buffer().unwrap().to_f32().unwrap()[2], 0.25);
    }

    #[test]
    fn png_round_trip_is_lossless_and_jpeg_decodes() {
        let rgb: Vec<u8> = (0..8 * 6 * 3).map(|i| (i * 7 % 251) as u8).collect();
        let buf = PixelBuffer::new(8, 6, PixelEncoding::Rgb8, rgb).unwrap();
        let png = compress(&buf, Header::default(), "png", 90).unwrap();
        assert_eq!(png.decode().unwrap(), buf);
        let jpeg = compress(&buf, Header::default(), "rgb8; jpeg compressed bgr8", 90).unwrap();
        let back = jpeg.decode().unwrap();
        assert_eq!((back.width, back.height, back.encoding), (8, 6, PixelEncoding::Rgb8));
    }

    #[test]
    fn corrupt_compressed_image_is_an_error() {
        let bad = CompressedImage { format: "jpeg".into(), data: vec![0xFF, 0xD8, 0x00, 0x13], ..Default::default() };
        assert!(matches!(bad.decode(), Err(ImageError::Decode { .. })));
        let unknown = CompressedImage { format: "tiff".into(), ..Default::default() };
        assert!(matches!(unknown.decode(), Err(ImageError::UnsupportedCompression(_))));
    }
}
