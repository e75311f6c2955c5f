//! Image buffers: owned [`Image`] and borrowed, strided [`ImageView`] / [`ImageViewMut`].
//!
//! Pixel convention (used everywhere in touchdown): the centre of pixel (col c, row r) sits at the
//! continuous coordinates (u, v) = (c, r); u grows to the right, v grows downward. A pixel covers
//! [c − 0.5, c + 0.5) × [r − 0.5, r + 0.5).
//!
//! Owned images are contiguous (stride = width); views keep the stride of the image they borrow
//! from, so a region of interest is a view, never a copy.

mod convert;
pub mod draw;
pub mod frame;
mod io;

pub use convert::{
    gray_from_rgb_average, gray_from_rgb_average_into, gray_from_rgb_bt601,
    gray_from_rgb_bt601_into,
};
pub use frame::{gray_from_bayer_into, BayerPattern, Frame, FrameKind, FrameView};
pub use io::{
    decode_frame, load_frame, load_gray, load_rgb, save_gray, save_rgb, FrameFormat, ImageIoError,
};

/// An 8-bit RGB pixel.
pub type Rgb = [u8; 3];
/// An owned 8-bit gray image.
pub type GrayImage = Image<u8>;
/// An owned 8-bit RGB image.
pub type RgbImage = Image<Rgb>;

/// Errors from building images or views.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
pub enum ImageError {
    /// The buffer length does not match width × height.
    #[error("buffer holds {got} pixels, {width}x{height} needs {needed}")]
    BufferSize {
        /// Image width in pixels.
        width: usize,
        /// Image height in pixels.
        height: usize,
        /// Pixels needed.
        needed: usize,
        /// Pixels given.
        got: usize,
    },
    /// A region of interest does not lie inside the image.
    #[error(
        "region {col},{row} {width}x{height} is outside the {image_width}x{image_height} image"
    )]
    RoiOutside {
        /// Left column of the region.
        col: usize,
        /// Top row of the region.
        row: usize,
        /// Region width.
        width: usize,
        /// Region height.
        height: usize,
        /// Image width.
        image_width: usize,
        /// Image height.
        image_height: usize,
    },
}

/// An owned image with contiguous rows.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Image<P> {
    width: usize,
    height: usize,
    data: Vec<P>,
}

/// A borrowed, possibly strided, read-only image.
#[derive(Clone, Copy, Debug)]
pub struct ImageView<'a, P> {
    width: usize,
    height: usize,
    stride: usize,
    data: &'a [P],
}

/// The empty (0×0) view.
impl<P> Default for ImageView<'_, P> {
    fn default() -> Self {
        Self {
            width: 0,
            height: 0,
            stride: 0,
            data: &[],
        }
    }
}

/// A borrowed, possibly strided, writable image.
#[derive(Debug)]
pub struct ImageViewMut<'a, P> {
    width: usize,
    height: usize,
    stride: usize,
    data: &'a mut [P],
}

fn check_roi(
    image_width: usize,
    image_height: usize,
    col: usize,
    row: usize,
    width: usize,
    height: usize,
) -> Result<(), ImageError> {
    let inside = col.checked_add(width).is_some_and(|e| e <= image_width)
        && row.checked_add(height).is_some_and(|e| e <= image_height);
    if inside {
        Ok(())
    } else {
        Err(ImageError::RoiOutside {
            col,
            row,
            width,
            height,
            image_width,
            image_height,
        })
    }
}

impl<P> Default for Image<P> {
    /// An empty 0×0 image.
    fn default() -> Self {
        Self {
            width: 0,
            height: 0,
            data: Vec::new(),
        }
    }
}

impl<P: Copy + Default> Image<P> {
    /// A `width` × `height` image filled with `P::default()` (black).
    pub fn new(width: usize, height: usize) -> Self {
        Self::filled(width, height, P::default())
    }

    /// A `width` × `height` image filled with `value`.
    pub fn filled(width: usize, height: usize, value: P) -> Self {
        Self {
            width,
            height,
            data: vec![value; width * height],
        }
    }

    /// Wraps a row-major buffer of exactly `width * height` pixels.
    pub fn from_vec(width: usize, height: usize, data: Vec<P>) -> Result<Self, ImageError> {
        let needed = width * height;
        if data.len() != needed {
            return Err(ImageError::BufferSize {
                width,
                height,
                needed,
                got: data.len(),
            });
        }
        Ok(Self {
            width,
            height,
            data,
        })
    }

    /// Builds an image by calling `f(col, row)` for every pixel.
    pub fn from_fn(width: usize, height: usize, mut f: impl FnMut(usize, usize) -> P) -> Self {
        let mut data = Vec::with_capacity(width * height);
        for row in 0..height {
            for col in 0..width {
                data.push(f(col, row));
            }
        }
        Self {
            width,
            height,
            data,
        }
    }

    /// Changes the size, reusing the allocation when it is large enough. Contents are unspecified
    /// afterwards (callers overwrite every pixel); this keeps per-frame buffers allocation-free.
    pub fn resize(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        self.data.resize(width * height, P::default());
    }

    /// Makes room for `width`×`height` pixels, so that a later [`Self::resize`] within that
    /// allocates nothing; the image itself is unchanged.
    pub fn reserve(&mut self, width: usize, height: usize) {
        let n = width * height;
        if self.data.capacity() < n {
            self.data.reserve(n - self.data.len());
        }
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// The pixels, row-major, contiguous.
    pub fn as_slice(&self) -> &[P] {
        &self.data
    }

    /// The pixels, row-major, contiguous, writable.
    pub fn as_mut_slice(&mut self) -> &mut [P] {
        &mut self.data
    }

    /// Consumes the image, returning its buffer.
    pub fn into_vec(self) -> Vec<P> {
        self.data
    }

    /// The pixel at (col, row), or `None` outside the image.
    pub fn get(&self, col: usize, row: usize) -> Option<P> {
        (col < self.width && row < self.height).then(|| self.data[row * self.width + col])
    }

    /// Sets the pixel at (col, row); does nothing outside the image.
    pub fn set(&mut self, col: usize, row: usize, value: P) {
        if col < self.width && row < self.height {
            self.data[row * self.width + col] = value;
        }
    }

    /// One row of pixels.
    ///
    /// # Panics
    /// When `row >= height`.
    pub fn row(&self, row: usize) -> &[P] {
        &self.data[row * self.width..(row + 1) * self.width]
    }

    /// One row of pixels, writable.
    ///
    /// # Panics
    /// When `row >= height`.
    pub fn row_mut(&mut self, row: usize) -> &mut [P] {
        &mut self.data[row * self.width..(row + 1) * self.width]
    }

    /// A view of the whole image.
    pub fn view(&self) -> ImageView<'_, P> {
        ImageView {
            width: self.width,
            height: self.height,
            stride: self.width,
            data: &self.data,
        }
    }

    /// A writable view of the whole image.
    pub fn view_mut(&mut self) -> ImageViewMut<'_, P> {
        ImageViewMut {
            width: self.width,
            height: self.height,
            stride: self.width,
            data: &mut self.data,
        }
    }

    /// A view of the region starting at (col, row), without copying.
    pub fn roi(
        &self,
        col: usize,
        row: usize,
        width: usize,
        height: usize,
    ) -> Result<ImageView<'_, P>, ImageError> {
        self.view().roi(col, row, width, height)
    }
}

impl<'a, P: Copy> ImageView<'a, P> {
    /// Wraps a strided buffer: pixel (col, row) is `data[row * stride + col]`.
    pub fn from_slice(
        width: usize,
        height: usize,
        stride: usize,
        data: &'a [P],
    ) -> Result<Self, ImageError> {
        let needed = if height == 0 {
            0
        } else {
            (height - 1) * stride + width
        };
        if stride < width || data.len() < needed {
            return Err(ImageError::BufferSize {
                width,
                height,
                needed,
                got: data.len(),
            });
        }
        Ok(Self {
            width,
            height,
            stride,
            data,
        })
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// Distance in pixels between the starts of two consecutive rows.
    pub fn stride(&self) -> usize {
        self.stride
    }

    /// One row of pixels.
    ///
    /// # Panics
    /// When `row >= height`.
    pub fn row(&self, row: usize) -> &'a [P] {
        let start = row * self.stride;
        &self.data[start..start + self.width]
    }

    /// The pixel at (col, row), or `None` outside the view.
    pub fn get(&self, col: usize, row: usize) -> Option<P> {
        (col < self.width && row < self.height).then(|| self.data[row * self.stride + col])
    }

    /// The pixel at (col, row) without a bounds check on the view (the slice is still checked).
    #[inline]
    pub fn at(&self, col: usize, row: usize) -> P {
        debug_assert!(col < self.width && row < self.height);
        self.data[row * self.stride + col]
    }

    /// A sub-view starting at (col, row) of this view.
    pub fn roi(
        &self,
        col: usize,
        row: usize,
        width: usize,
        height: usize,
    ) -> Result<ImageView<'a, P>, ImageError> {
        check_roi(self.width, self.height, col, row, width, height)?;
        let start = row * self.stride + col;
        let data = if width == 0 || height == 0 {
            &self.data[0..0]
        } else {
            &self.data[start..]
        };
        Ok(ImageView {
            width,
            height,
            stride: self.stride,
            data,
        })
    }

    /// Copies the view into an owned, contiguous image.
    pub fn to_image(&self) -> Image<P>
    where
        P: Default,
    {
        let mut data = Vec::with_capacity(self.width * self.height);
        for row in 0..self.height {
            data.extend_from_slice(self.row(row));
        }
        Image {
            width: self.width,
            height: self.height,
            data,
        }
    }
}

impl<P: Copy> ImageViewMut<'_, P> {
    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// One row of pixels, writable.
    ///
    /// # Panics
    /// When `row >= height`.
    pub fn row_mut(&mut self, row: usize) -> &mut [P] {
        let start = row * self.stride;
        &mut self.data[start..start + self.width]
    }

    /// A writable sub-view starting at (col, row).
    pub fn roi_mut(
        &mut self,
        col: usize,
        row: usize,
        width: usize,
        height: usize,
    ) -> Result<ImageViewMut<'_, P>, ImageError> {
        check_roi(self.width, self.height, col, row, width, height)?;
        let start = row * self.stride + col;
        let stride = self.stride;
        let data = if width == 0 || height == 0 {
            &mut self.data[0..0]
        } else {
            &mut self.data[start..]
        };
        Ok(ImageViewMut {
            width,
            height,
            stride,
            data,
        })
    }

    /// Sets every pixel of the view to `value`.
    pub fn fill(&mut self, value: P) {
        for row in 0..self.height {
            self.row_mut(row).fill(value);
        }
    }
}

/// The region (col, row, width, height) of a `width` × `height` image covered by the box
/// [u0, u1] × [v0, v1] (pixels, grown outward to whole pixels and clamped to the image); `None`
/// when it is under 16 pixels on a side or covers more than `max_area_ratio` of the image.
pub fn region_of_box(
    (u0, v0, u1, v1): (f64, f64, f64, f64),
    width: usize,
    height: usize,
    max_area_ratio: f64,
) -> Option<(usize, usize, usize, usize)> {
    let (w, h) = (width as f64, height as f64);
    let c0 = u0.floor().clamp(0.0, w);
    let r0 = v0.floor().clamp(0.0, h);
    let c1 = u1.ceil().clamp(0.0, w);
    let r1 = v1.ceil().clamp(0.0, h);
    let area = (c1 - c0) * (r1 - r0);
    if !(c1 - c0 >= 16.0 && r1 - r0 >= 16.0) || area > max_area_ratio * w * h {
        return None;
    }
    Some((
        c0 as usize,
        r0 as usize,
        (c1 - c0) as usize,
        (r1 - r0) as usize,
    ))
}

/// A gray view as an RGB image (each pixel's level in all three channels), for drawing in
/// colour over it.
pub fn rgb_from_gray(gray: &ImageView<'_, u8>) -> RgbImage {
    RgbImage::from_fn(gray.width(), gray.height(), |c, r| {
        let g = gray.at(c, r);
        [g, g, g]
    })
}

/// Bilinear sample of a gray view at continuous (u, v), pixel centres at integers. Coordinates are
/// clamped to the image, so the border pixels extend outward. Returns 0 for an empty view.
#[inline]
pub fn sample_bilinear(view: &ImageView<'_, u8>, u: f64, v: f64) -> f64 {
    sample_bilinear_mapped(view, u, v, |p| p as f64)
}

/// [`sample_bilinear`] for a point inside the view, away from its last column and row (the
/// inner loop of the circles the `sectors` family reads, which lie inside the frame): no
/// clamping and one index for the four pixels. Elsewhere it is [`sample_bilinear`]; the value
/// is the same either way, to the bit.
#[inline]
pub fn sample_bilinear_inside(view: &ImageView<'_, u8>, u: f64, v: f64) -> f64 {
    // Truncation is the floor for u, v ≥ 0 (see `sample_bilinear_mapped`); through i32, whose
    // conversions to and from f64 are one instruction each (usize's are several).
    let (c0, r0) = (u as i32, v as i32);
    if !(u >= 0.0 && v >= 0.0 && (c0 as usize) + 1 < view.width && (r0 as usize) + 1 < view.height)
    {
        return sample_bilinear(view, u, v);
    }
    let i = r0 as usize * view.stride + c0 as usize;
    let (top_row, bottom_row) = (&view.data[i..i + 2], &view.data[i + view.stride..][..2]);
    let (fu, fv) = (u - f64::from(c0), v - f64::from(r0));
    let (p00, p10) = (f64::from(top_row[0]), f64::from(top_row[1]));
    let (p01, p11) = (f64::from(bottom_row[0]), f64::from(bottom_row[1]));
    interpolate(p00, p10, p01, p11, fu, fv)
}

/// The bilinear blend of four neighbouring values at fractions (`fu`, `fv`) from `p00`: the
/// one formula of [`sample_bilinear_mapped`] and [`sample_bilinear_inside`], so that they agree
/// to the bit.
#[inline]
pub(crate) fn interpolate(p00: f64, p10: f64, p01: f64, p11: f64, fu: f64, fv: f64) -> f64 {
    let top = p00 + (p10 - p00) * fu;
    let bottom = p01 + (p11 - p01) * fu;
    top + (bottom - top) * fv
}

/// Bilinear sample of `map(pixel)` at (u, v): the pixels are mapped first, then interpolated
/// (for example through an inverse-gamma table, to interpolate linear light). Clamped like
/// [`sample_bilinear`].
#[inline]
pub fn sample_bilinear_mapped(
    view: &ImageView<'_, u8>,
    u: f64,
    v: f64,
    map: impl Fn(u8) -> f64,
) -> f64 {
    if view.width == 0 || view.height == 0 {
        return 0.0;
    }
    let max_u = (view.width - 1) as f64;
    let max_v = (view.height - 1) as f64;
    let u = if u.is_finite() {
        u.clamp(0.0, max_u)
    } else {
        0.0
    };
    let v = if v.is_finite() {
        v.clamp(0.0, max_v)
    } else {
        0.0
    };
    // u, v ≥ 0 here: truncation is the floor (a libm call on x86-64's baseline, which has no
    // rounding instruction; this is the inner loop of every circle and warp).
    let c0 = u as usize;
    let r0 = v as usize;
    let c1 = (c0 + 1).min(view.width - 1);
    let r1 = (r0 + 1).min(view.height - 1);
    let fu = u - c0 as f64;
    let fv = v - r0 as f64;
    let p00 = map(view.at(c0, r0));
    let p10 = map(view.at(c1, r0));
    let p01 = map(view.at(c0, r1));
    let p11 = map(view.at(c1, r1));
    interpolate(p00, p10, p01, p11, fu, fv)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_inside_sampler_gives_the_bilinear_samples_value_to_the_bit() {
        let image = GrayImage::from_fn(23, 17, |c, r| ((c * 37 + r * 101 + c * r) % 256) as u8);
        // A view with a stride wider than its width, too.
        let roi = image.view().roi(3, 2, 15, 11).unwrap();
        let mut rng = crate::random::SplitMix64::new(7);
        for view in [image.view(), roi] {
            let (w, h) = (view.width() as f64, view.height() as f64);
            for _ in 0..5000 {
                let (u, v) = (rng.range(-2.0, w + 1.0), rng.range(-2.0, h + 1.0));
                assert_eq!(
                    sample_bilinear_inside(&view, u, v).to_bits(),
                    sample_bilinear(&view, u, v).to_bits(),
                    "({u}, {v})"
                );
            }
            // The last column and row, the corners, and what is not a number.
            for (u, v) in [
                (w - 1.0, 0.5),
                (0.5, h - 1.0),
                (0.0, 0.0),
                (w - 1.0, h - 1.0),
            ] {
                assert_eq!(
                    sample_bilinear_inside(&view, u, v),
                    sample_bilinear(&view, u, v)
                );
            }
            assert_eq!(
                sample_bilinear_inside(&view, f64::NAN, 1.0),
                sample_bilinear(&view, f64::NAN, 1.0)
            );
        }
    }

    #[test]
    fn a_box_becomes_the_whole_pixels_it_touches_within_the_image() {
        // Grown outward, clamped at the border.
        assert_eq!(
            region_of_box((-3.5, 10.2, 40.1, 30.0), 64, 48, 1.0),
            Some((0, 10, 41, 20))
        );
        // Under 16 pixels on a side, or over the area allowed.
        assert_eq!(region_of_box((0.0, 0.0, 15.0, 40.0), 64, 48, 1.0), None);
        assert_eq!(region_of_box((0.0, 0.0, 64.0, 48.0), 64, 48, 0.5), None);
        assert_eq!(
            region_of_box((0.0, 0.0, 64.0, 48.0), 64, 48, 1.0),
            Some((0, 0, 64, 48))
        );
        // Outside the image altogether, or not a number.
        assert_eq!(region_of_box((100.0, 0.0, 140.0, 40.0), 64, 48, 1.0), None);
        assert_eq!(
            region_of_box((f64::NAN, 0.0, 40.0, 40.0), 64, 48, 1.0),
            None
        );
    }

    fn ramp() -> GrayImage {
        GrayImage::from_fn(5, 4, |c, r| (r * 10 + c) as u8)
    }

    #[test]
    fn roi_is_a_view_with_the_parent_stride() {
        let img = ramp();
        let roi = img.roi(1, 2, 3, 2).unwrap();
        assert_eq!(roi.stride(), 5);
        assert_eq!(roi.row(0), &[21, 22, 23]);
        assert_eq!(roi.row(1), &[31, 32, 33]);
        let inner = roi.roi(1, 1, 2, 1).unwrap();
        assert_eq!(inner.row(0), &[32, 33]);
        assert_eq!(inner.to_image().as_slice(), &[32, 33]);
    }

    #[test]
    fn roi_outside_is_an_error() {
        let img = ramp();
        assert!(matches!(
            img.roi(4, 0, 2, 1),
            Err(ImageError::RoiOutside { .. })
        ));
        assert!(img.roi(usize::MAX, 0, 2, 1).is_err());
        assert!(img.roi(5, 4, 0, 0).is_ok());
    }

    #[test]
    fn from_vec_checks_the_size() {
        assert!(GrayImage::from_vec(2, 2, vec![0; 3]).is_err());
        assert!(GrayImage::from_vec(0, 0, vec![]).is_ok());
    }

    #[test]
    fn mutable_roi_writes_through() {
        let mut img = GrayImage::new(4, 3);
        img.view_mut().roi_mut(1, 1, 2, 2).unwrap().fill(7);
        assert_eq!(img.row(0), &[0, 0, 0, 0]);
        assert_eq!(img.row(1), &[0, 7, 7, 0]);
        assert_eq!(img.row(2), &[0, 7, 7, 0]);
    }

    #[test]
    fn bilinear_interpolates_between_centres() {
        let img = ramp();
        let v = img.view();
        assert_eq!(sample_bilinear(&v, 1.0, 2.0), 21.0);
        assert!((sample_bilinear(&v, 1.5, 2.5) - 26.5).abs() < 1e-12);
        assert_eq!(sample_bilinear(&v, -3.0, -3.0), 0.0);
        assert_eq!(sample_bilinear(&v, f64::NAN, 1.0), 10.0);
    }
}
