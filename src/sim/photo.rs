//! Photographed ground: one photo tiled over the plane, or a patchwork of several (paving beside
//! grass beside gravel), each patch its own photo at its own scale and brightness, so that a
//! scene has real image statistics (edges, texture) and the seams between surfaces.
//!
//! The photos come from a folder ([`GroundLibrary`]): the repository's `data/ground/` by
//! default (photographs and textures from Debian packages, their licences in its README).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::texture::MipMap;
use crate::image::GrayImage;

/// One photo of a patchwork: its texture, scale and brightness.
#[derive(Clone, Debug)]
pub struct PhotoPatch {
    /// The photo as linear reflectance, mip-mapped (its central square).
    pub texture: Arc<MipMap>,
    /// Ground size of one photo pixel, metres.
    pub m_per_px: f64,
    /// Reflectance factor (a darker or a brighter surface of the same kind).
    pub gain: f32,
}

impl PhotoPatch {
    /// The central square of `photo` (8-bit, sRGB-like gray) at `m_per_px` metres per pixel.
    pub fn new(photo: &GrayImage, m_per_px: f64, gain: f32) -> Self {
        Self {
            texture: Arc::new(MipMap::from_print(&central_square(photo))),
            m_per_px,
            gain,
        }
    }

    /// Ground side of one tile, metres.
    pub fn tile_m(&self) -> f64 {
        self.texture.size() as f64 * self.m_per_px
    }

    /// Reflectance at ground point (x, y), the tile shifted by (ox, oy) metres.
    #[inline]
    fn albedo(&self, x: f32, y: f32, footprint: f32) -> f32 {
        let tile = self.tile_m() as f32;
        let u = (x / tile).rem_euclid(1.0);
        let v = (-y / tile).rem_euclid(1.0);
        self.gain * self.texture.sample(u, v, footprint / tile)
    }
}

/// A photograph of real ground (grass, tarmac, a roof) tiled over the plane, or a patchwork of
/// several: rows `patch_m` high, each row shifted by a random fraction of a patch (as paving
/// slabs are laid), each patch a photo, a tile offset and a brightness drawn from its cell.
#[derive(Clone, Debug)]
pub struct GroundPhoto {
    patches: Vec<PhotoPatch>,
    /// Side of a patch, metres; 0 with one photo tiled everywhere.
    patch_m: f64,
    seed: u32,
}

impl GroundPhoto {
    /// The central square of `photo` (8-bit, sRGB-like gray) at `m_per_px` metres per pixel,
    /// tiled over the whole plane.
    pub fn new(photo: &GrayImage, m_per_px: f64) -> Self {
        Self {
            patches: vec![PhotoPatch::new(photo, m_per_px, 1.0)],
            patch_m: 0.0,
            seed: 0,
        }
    }

    /// A patchwork of `patches` in cells of `patch_m` metres (at least one patch; `patch_m`
    /// positive), laid out by `seed`.
    pub fn patchwork(patches: Vec<PhotoPatch>, patch_m: f64, seed: u32) -> Self {
        assert!(
            !patches.is_empty() && patch_m > 0.0,
            "a patchwork needs photos"
        );
        Self {
            patches,
            patch_m,
            seed,
        }
    }

    /// Ground side of one tile of the first photo, metres.
    pub fn tile_m(&self) -> f64 {
        self.patches[0].tile_m()
    }

    /// The patch cell of ground point (x, y): its row, column and the distance to its nearest
    /// seam, metres.
    #[inline]
    fn cell(&self, x: f32, y: f32) -> (i32, i32, f32) {
        let p = self.patch_m as f32;
        let ry = y / p;
        let row = ry.floor();
        let shift = unit(hash3(row as i32, 0x7FFF, self.seed));
        let rx = x / p + shift;
        let col = rx.floor();
        let dy = (ry - row).min(1.0 - (ry - row));
        let dx = (rx - col).min(1.0 - (rx - col));
        (row as i32, col as i32, p * dx.min(dy))
    }

    /// Reflectance at ground point (x, y) over a sample footprint of `footprint` metres.
    #[inline]
    pub(super) fn albedo(&self, x: f32, y: f32, footprint: f32) -> f32 {
        if self.patch_m <= 0.0 {
            return self.patches[0].albedo(x, y, footprint);
        }
        let (row, col, _) = self.cell(x, y);
        let h = hash3(row, col, self.seed);
        let patch = &self.patches[(h % self.patches.len() as u64) as usize];
        let tile = patch.tile_m() as f32;
        let (ox, oy) = (unit(h >> 13) * tile, unit(h.rotate_left(29)) * tile);
        let gain = 0.8 + 0.35 * unit(h.rotate_left(47));
        gain * patch.albedo(x + ox, y + oy, footprint)
    }

    /// Whether ground point (x, y) is within `margin` metres of a seam between patches (a
    /// pixel there needs its sub-samples).
    #[inline]
    pub(super) fn near_seam(&self, x: f32, y: f32, margin: f32) -> bool {
        self.patch_m > 0.0 && self.cell(x, y).2 <= margin
    }
}

/// A well-mixed 64-bit hash of a cell and a seed.
#[inline]
fn hash3(a: i32, b: i32, seed: u32) -> u64 {
    let mut z = (a as u32 as u64) << 32 | b as u32 as u64;
    z ^= (seed as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The top 24 bits of `h` as a number in [0, 1).
#[inline]
fn unit(h: u64) -> f32 {
    (h >> 40) as f32 / (1u64 << 24) as f32
}

/// The largest centred square of `img`.
fn central_square(img: &GrayImage) -> GrayImage {
    let n = img.width().min(img.height()).max(1);
    let (c0, r0) = (
        (img.width() - n.min(img.width())) / 2,
        (img.height() - n.min(img.height())) / 2,
    );
    GrayImage::from_fn(n, n, |c, r| img.get(c0 + c, r0 + r).unwrap_or(128))
}

/// Where the ground photos are: a folder of images by name.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GroundLibrary {
    dir: PathBuf,
}

/// The environment variable that names the ground photos' folder.
pub const GROUND_DIR_VAR: &str = "TOUCHDOWN_GROUND_DIR";

/// An error finding or reading a ground photo.
#[derive(Debug, thiserror::Error)]
pub enum GroundError {
    /// The folder is not there.
    #[error(
        "no ground photos at {0} (the repository's data/ground; give another with --ground-dir \
         or TOUCHDOWN_GROUND_DIR)"
    )]
    Missing(PathBuf),
    /// A photo could not be read.
    #[error("ground photo {path}: {source}")]
    Photo {
        /// The file.
        path: PathBuf,
        /// Why.
        source: crate::image::ImageIoError,
    },
}

impl PartialEq for GroundError {
    fn eq(&self, other: &Self) -> bool {
        self.to_string() == other.to_string()
    }
}

impl GroundLibrary {
    /// The folder `dir`, else the one `TOUCHDOWN_GROUND_DIR` names, else the repository's
    /// `data/ground`; an error when it is not a folder.
    pub fn locate(dir: Option<&Path>) -> Result<Self, GroundError> {
        let dir = match dir {
            Some(d) => d.to_path_buf(),
            None => match std::env::var_os(GROUND_DIR_VAR) {
                Some(d) => PathBuf::from(d),
                None => Path::new(env!("CARGO_MANIFEST_DIR")).join("data/ground"),
            },
        };
        if dir.is_dir() {
            Ok(Self { dir })
        } else {
            Err(GroundError::Missing(dir))
        }
    }

    /// The folder.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Photo `name` of the folder as gray.
    pub fn load(&self, name: &str) -> Result<GrayImage, GroundError> {
        let path = self.dir.join(name);
        crate::image::load_gray(&path).map_err(|source| GroundError::Photo { path, source })
    }

    /// A patchwork of the named photos, each at its scale (metres per pixel), brightness
    /// `gain`, in cells of `patch_m` metres.
    pub fn patchwork(
        &self,
        photos: &[(&str, f64)],
        gain: f32,
        patch_m: f64,
        seed: u32,
    ) -> Result<GroundPhoto, GroundError> {
        let patches = photos
            .iter()
            .map(|(name, m_per_px)| Ok(PhotoPatch::new(&self.load(name)?, *m_per_px, gain)))
            .collect::<Result<Vec<_>, GroundError>>()?;
        if patches.is_empty() {
            return Err(GroundError::Missing(self.dir.clone()));
        }
        Ok(GroundPhoto::patchwork(patches, patch_m, seed))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(v: u8) -> GrayImage {
        GrayImage::from_fn(16, 16, |_, _| v)
    }

    #[test]
    fn a_patchwork_is_deterministic_and_mixes_its_photos_by_cell() {
        let patches = || {
            vec![
                PhotoPatch::new(&flat(40), 0.01, 1.0),
                PhotoPatch::new(&flat(200), 0.01, 1.0),
            ]
        };
        let a = GroundPhoto::patchwork(patches(), 2.0, 7);
        let b = GroundPhoto::patchwork(patches(), 2.0, 7);
        let mut values = Vec::new();
        for i in 0..20 {
            for j in 0..20 {
                let (x, y) = (i as f32 * 1.3 - 13.0, j as f32 * 1.1 - 11.0);
                let v = a.albedo(x, y, 0.01);
                assert_eq!(v, b.albedo(x, y, 0.01));
                values.push(v);
            }
        }
        let dark = values.iter().filter(|&&v| v < 0.1).count();
        let bright = values.iter().filter(|&&v| v > 0.3).count();
        assert!(
            dark > 50 && bright > 50,
            "{dark} dark, {bright} bright samples"
        );
        // Inside one cell the photo and gain are constant (a flat photo: one value).
        let c = a.albedo(0.9, 0.9, 0.01);
        let (row, col, _) = a.cell(0.9, 0.9);
        for k in 0..10 {
            let (x, y) = (0.9 + 0.01 * k as f32, 0.9);
            if a.cell(x, y).0 == row && a.cell(x, y).1 == col {
                assert_eq!(a.albedo(x, y, 0.01), c);
            }
        }
    }

    #[test]
    fn seams_are_found_at_cell_borders() {
        let g = GroundPhoto::patchwork(vec![PhotoPatch::new(&flat(100), 0.01, 1.0)], 2.0, 3);
        // Rows are 2 m high: y = 0 and y = 2 are seams, y = 1 is a row's middle.
        assert!(g.near_seam(0.37, 0.01, 0.05));
        assert!(g.near_seam(5.0, 1.99, 0.05));
        let (_, _, d) = g.cell(0.0, 1.0);
        assert!(d <= 1.0 + 1e-6);
        // One photo tiled everywhere has no seams.
        assert!(!GroundPhoto::new(&flat(100), 0.01).near_seam(0.0, 0.0, 1.0));
    }

    #[test]
    fn the_library_reads_the_repository_photos_and_names_what_is_missing() {
        let lib = GroundLibrary::locate(Some(Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/data/ground"
        ))))
        .unwrap();
        let photo = lib.load("gimp_brick.png").unwrap();
        assert!(photo.width() >= 64 && photo.height() >= 64);
        let err = lib.load("no_such_photo.png").unwrap_err();
        assert!(err.to_string().contains("no_such_photo.png"), "{err}");
        let err = GroundLibrary::locate(Some(Path::new("/nonexistent/ground"))).unwrap_err();
        assert!(err.to_string().contains("--ground-dir"), "{err}");
    }
}
