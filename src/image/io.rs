//! Loading and saving PNG, JPEG and PGM/PPM images through the `image` crate.

use std::path::{Path, PathBuf};

use image::ImageDecoder;

use super::{BayerPattern, Frame, GrayImage, Image, RgbImage};

/// Errors from reading or writing image files.
#[derive(Debug, thiserror::Error)]
pub enum ImageIoError {
    /// The file could not be opened, decoded or written.
    #[error("cannot read image {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What the decoder said.
        source: image::ImageError,
    },
    /// The file declares a picture bigger than the frames it may be (the camera's), and was
    /// not decoded.
    #[error("image {path} is {width}×{height}, bigger than the camera's {max_width}×{max_height}: not decoded")]
    TooLarge {
        /// The file.
        path: PathBuf,
        /// Its declared width.
        width: u64,
        /// Its declared height.
        height: u64,
        /// The largest width taken.
        max_width: usize,
        /// The largest height taken.
        max_height: usize,
    },
    /// The file could not be written.
    #[error("cannot write image {path}: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What the encoder said.
        source: image::ImageError,
    },
}

fn open(path: &Path) -> Result<image::DynamicImage, ImageIoError> {
    open_within(path, None)
}

fn reader(
    path: &Path,
) -> Result<image::ImageReader<std::io::BufReader<std::fs::File>>, ImageIoError> {
    let io = |e| ImageIoError::Read {
        path: path.to_owned(),
        source: image::ImageError::IoError(e),
    };
    image::ImageReader::open(path)
        .map_err(io)?
        .with_guessed_format()
        .map_err(io)
}

/// Decodes `path`; with `max` (a frame's largest width and height), a file whose header
/// declares more is refused before anything is decoded, and the decoder may take no more
/// memory than such a frame needs (16-bit RGBA: 8 bytes a pixel), not its 512 MiB default.
fn open_within(
    path: &Path,
    max: Option<(usize, usize)>,
) -> Result<image::DynamicImage, ImageIoError> {
    decode_within(reader(path)?, path, max)
}

/// [`open_within`] on any reader, `path` naming it in errors.
fn decode_within<R: std::io::BufRead + std::io::Seek>(
    reader: image::ImageReader<R>,
    path: &Path,
    max: Option<(usize, usize)>,
) -> Result<image::DynamicImage, ImageIoError> {
    let read = |source| ImageIoError::Read {
        path: path.to_owned(),
        source,
    };
    let Some((max_width, max_height)) = max else {
        return reader.decode().map_err(read);
    };
    // One read of the file: its header's size is checked on the decoder that then decodes it.
    let mut decoder = reader.into_decoder().map_err(read)?;
    let (width, height) = decoder.dimensions();
    if width as usize > max_width || height as usize > max_height {
        return Err(ImageIoError::TooLarge {
            path: path.to_owned(),
            width: width.into(),
            height: height.into(),
            max_width,
            max_height,
        });
    }
    let mut limits = image::Limits::default();
    limits.max_image_width = u32::try_from(max_width).ok();
    limits.max_image_height = u32::try_from(max_height).ok();
    limits.max_alloc = Some((max_width as u64 * max_height as u64 * 8).max(1 << 20) + (1 << 20));
    decoder.set_limits(limits).map_err(read)?;
    image::DynamicImage::from_decoder(decoder).map_err(read)
}

/// Loads any supported image file as 8-bit gray: gray files as they are, colour files by
/// BT.601 luma ([`super::gray_from_rgb_bt601`]).
pub fn load_gray(path: &Path) -> Result<GrayImage, ImageIoError> {
    match open(path)? {
        image::DynamicImage::ImageLuma8(g) => {
            let (w, h) = g.dimensions();
            Ok(Image::from_vec(w as usize, h as usize, g.into_raw())
                .expect("decoder gives w*h pixels"))
        }
        other => Ok(super::gray_from_rgb_bt601(&rgb_image(other).view())),
    }
}

/// Loads any supported image file as a frame in the form `format` asks for: a colour file as
/// RGB when `format.colour` (else its BT.601 luma, as [`load_gray`]), a gray file as a raw
/// mosaic when `format.bayer` names its pattern (else as gray).
pub fn load_frame(path: &Path, format: FrameFormat) -> Result<Frame, ImageIoError> {
    Ok(frame_as(open_within(path, format.max_size)?, format))
}

/// [`load_frame`] on an image file's bytes in memory (a frame received rather than read from
/// disk): the format is guessed from the bytes; errors name the file `<memory>`.
pub fn decode_frame(bytes: &[u8], format: FrameFormat) -> Result<Frame, ImageIoError> {
    let path = Path::new("<memory>");
    let reader = image::ImageReader::new(std::io::Cursor::new(bytes))
        .with_guessed_format()
        .map_err(|e| ImageIoError::Read {
            path: path.to_owned(),
            source: image::ImageError::IoError(e),
        })?;
    Ok(frame_as(
        decode_within(reader, path, format.max_size)?,
        format,
    ))
}

fn frame_as(img: image::DynamicImage, format: FrameFormat) -> Frame {
    let has_colour = img.color().has_color();
    if has_colour && format.colour {
        return Frame::Rgb(rgb_image(img));
    }
    let gray = match img {
        image::DynamicImage::ImageLuma8(g) => {
            let (w, h) = g.dimensions();
            Image::from_vec(w as usize, h as usize, g.into_raw()).expect("decoder gives w*h pixels")
        }
        other => super::gray_from_rgb_bt601(&rgb_image(other).view()),
    };
    match format.bayer {
        Some(p) if !has_colour => Frame::Bayer(gray, p),
        _ => Frame::Gray(gray),
    }
}

/// The form frames are read in: colour kept for a family that reads it, single-channel frames
/// taken as raw mosaics of a pattern.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FrameFormat {
    /// Keep colour files as RGB (else they are read as gray).
    pub colour: bool,
    /// Single-channel frames are mosaics of this pattern.
    pub bayer: Option<BayerPattern>,
    /// The largest frame taken, width and height (the camera's): a file declaring a bigger
    /// picture is refused before it is decoded ([`ImageIoError::TooLarge`]); `None` takes any
    /// the decoder's default limits allow.
    pub max_size: Option<(usize, usize)>,
}

fn rgb_image(img: image::DynamicImage) -> RgbImage {
    let img = img.into_rgb8();
    let (w, h) = img.dimensions();
    let data = img
        .into_raw()
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    Image::from_vec(w as usize, h as usize, data).expect("decoder gives w*h pixels")
}

/// Loads any supported image file as 8-bit RGB.
pub fn load_rgb(path: &Path) -> Result<RgbImage, ImageIoError> {
    Ok(rgb_image(open(path)?))
}

fn save(
    path: &Path,
    bytes: &[u8],
    width: usize,
    height: usize,
    color: image::ExtendedColorType,
) -> Result<(), ImageIoError> {
    let err = |source| ImageIoError::Write {
        path: path.to_owned(),
        source,
    };
    let (w, h) = (
        u32::try_from(width).map_err(|_| err(too_large()))?,
        u32::try_from(height).map_err(|_| err(too_large()))?,
    );
    image::save_buffer(path, bytes, w, h, color).map_err(err)
}

fn too_large() -> image::ImageError {
    image::ImageError::Limits(image::error::LimitError::from_kind(
        image::error::LimitErrorKind::DimensionError,
    ))
}

/// Saves a gray image; the format follows the extension (`.png`, `.jpg`, `.pgm`).
pub fn save_gray(path: &Path, img: &GrayImage) -> Result<(), ImageIoError> {
    save(
        path,
        img.as_slice(),
        img.width(),
        img.height(),
        image::ExtendedColorType::L8,
    )
}

/// Saves an RGB image; the format follows the extension (`.png`, `.jpg`, `.ppm`).
pub fn save_rgb(path: &Path, img: &RgbImage) -> Result<(), ImageIoError> {
    let bytes: Vec<u8> = img.as_slice().iter().flatten().copied().collect();
    save(
        path,
        &bytes,
        img.width(),
        img.height(),
        image::ExtendedColorType::Rgb8,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn png_and_pgm_round_trip_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let img = GrayImage::from_fn(7, 3, |c, r| (c * 31 + r * 7) as u8);
        for name in ["a.png", "a.pgm"] {
            let path = dir.path().join(name);
            save_gray(&path, &img).unwrap();
            assert_eq!(load_gray(&path).unwrap(), img, "{name}");
        }
        let rgb = RgbImage::from_fn(2, 2, |c, r| [c as u8, r as u8, 9]);
        let path = dir.path().join("c.png");
        save_rgb(&path, &rgb).unwrap();
        assert_eq!(load_rgb(&path).unwrap(), rgb);
    }

    #[test]
    fn colour_files_load_as_bt601_gray() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.png");
        save_rgb(&path, &RgbImage::filled(2, 1, [255, 0, 0])).unwrap();
        assert_eq!(load_gray(&path).unwrap().as_slice(), &[77, 77]);
    }

    #[test]
    fn jpeg_round_trip_is_close() {
        let dir = tempfile::tempdir().unwrap();
        let img = GrayImage::filled(16, 16, 120);
        let path = dir.path().join("a.jpg");
        save_gray(&path, &img).unwrap();
        let back = load_gray(&path).unwrap();
        assert!(back.as_slice().iter().all(|&p| p.abs_diff(120) <= 2));
    }

    #[test]
    fn a_frame_decoded_from_memory_is_the_file_loaded() {
        let dir = tempfile::tempdir().unwrap();
        let rgb = RgbImage::from_fn(5, 4, |c, r| [c as u8 * 40, r as u8 * 60, 7]);
        let gray = GrayImage::from_fn(5, 4, |c, r| (c * 13 + r * 50) as u8);
        let (c, g) = (dir.path().join("c.png"), dir.path().join("g.pgm"));
        save_rgb(&c, &rgb).unwrap();
        save_gray(&g, &gray).unwrap();
        let formats = [
            FrameFormat::default(),
            FrameFormat {
                colour: true,
                bayer: Some(BayerPattern::Rggb),
                max_size: Some((5, 4)),
            },
        ];
        for path in [&c, &g] {
            let bytes = std::fs::read(path).unwrap();
            for format in formats {
                let from_file = load_frame(path, format).unwrap();
                assert_eq!(decode_frame(&bytes, format).unwrap(), from_file, "{path:?}");
            }
            let small = FrameFormat {
                max_size: Some((4, 4)),
                ..FrameFormat::default()
            };
            let err = decode_frame(&bytes, small).unwrap_err().to_string();
            assert!(err.contains("<memory>") && err.contains("5×4"), "{err}");
        }
        assert!(decode_frame(b"P5\n9 9\n255\n\x01", FrameFormat::default()).is_err());
        assert!(decode_frame(b"", FrameFormat::default()).is_err());
    }

    #[test]
    fn truncated_file_is_an_error_not_a_panic() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.png");
        save_gray(&path, &GrayImage::filled(32, 32, 5)).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap();
        assert!(load_gray(&path).is_err());
        assert!(load_gray(&dir.path().join("missing.png")).is_err());
        std::fs::write(&path, b"not an image").unwrap();
        assert!(load_gray(&path).is_err());
    }
}
