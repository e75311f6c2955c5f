//! Image operations on 8-bit gray views, each a stage the marker families compose:
//! [`integral`] images, [`threshold`] (adaptive mean, Otsu), [`canny`] edges and a binomial
//! blur, separable smoothing [`filter`]s, paper 003's low-light [`enhance`]ment, [`contours`] (Suzuki–Abe border
//! following with a two-level hierarchy), [`polygon`] (Douglas–Peucker), binary
//! [`morphology`] and sub-pixel chessboard [`corners`].
//!
//! Every operation writes into a buffer the caller owns and reuses, so a detector runs without
//! allocating once its buffers have grown to the frame size.

pub mod canny;
pub mod contours;
pub mod corners;
pub mod edges;
pub mod enhance;
pub mod filter;
pub mod integral;
pub mod morphology;
pub mod polygon;
pub mod threshold;

/// Index of the first non-zero byte of `row` at or after `from`; `row.len()` when there is none.
/// Eight bytes are tested at a time.
pub(crate) fn next_nonzero(row: &[u8], from: usize) -> usize {
    let mut k = from;
    while let Some(chunk) = row.get(k..k + 8) {
        let word = u64::from_le_bytes(chunk.try_into().expect("eight bytes"));
        if word != 0 {
            return k + (word.trailing_zeros() / 8) as usize;
        }
        k += 8;
    }
    while k < row.len() && row[k] == 0 {
        k += 1;
    }
    k.min(row.len())
}

/// Sorts `values` ascending: least-significant-digit radix sort on 11-bit digits, as many
/// passes as the largest value needs (two below 2²², a frame of four megapixels), each a count,
/// a prefix sum and a scatter through `tmp`, with no comparison to mispredict. For pixel
/// indices (a few thousand in a frame of a million); no allocation once `tmp` has grown.
pub fn radix_sort_u32(values: &mut [u32], tmp: &mut Vec<u32>) {
    const BITS: u32 = 11;
    const BUCKETS: usize = 1 << BITS;
    let Some(&max) = values.iter().max() else {
        return;
    };
    tmp.clear();
    tmp.resize(values.len(), 0);
    let passes = (u32::BITS - max.leading_zeros()).div_ceil(BITS);
    let mut in_values = true;
    for pass in 0..passes {
        let shift = pass * BITS;
        let (src, dst): (&[u32], &mut [u32]) = if in_values {
            (&*values, &mut tmp[..])
        } else {
            (&tmp[..], &mut *values)
        };
        let mut counts = [0usize; BUCKETS];
        for &v in src {
            counts[(v >> shift) as usize & (BUCKETS - 1)] += 1;
        }
        let mut sum = 0;
        for c in counts.iter_mut() {
            let n = *c;
            *c = sum;
            sum += n;
        }
        for &v in src {
            let bucket = &mut counts[(v >> shift) as usize & (BUCKETS - 1)];
            dst[*bucket] = v;
            *bucket += 1;
        }
        in_values = !in_values;
    }
    if !in_values {
        values.copy_from_slice(tmp);
    }
}

#[cfg(test)]
mod tests {
    use super::{canny, filter, integral, next_nonzero, threshold};
    use crate::image::GrayImage;

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(40))]
        #[test]
        fn the_avx2_versions_give_what_the_portable_ones_give(
            w in 1usize..90, h in 1usize..40, seed in 0u64..1000, window in 3usize..31,
        ) {
            // Smooth blobs and noise, so that every branch of the edge and threshold loops
            // is taken; sizes off the vector widths, so the tails are too.
            let mut rng = crate::random::SplitMix64::new(seed);
            let img = GrayImage::from_fn(w, h, |c, r| {
                let blob = 128.0 + 90.0 * ((c as f64 * 0.31).sin() * (r as f64 * 0.23).cos());
                (blob + rng.range(-30.0, 30.0)).clamp(0.0, 255.0) as u8
            });
            let run = || {
                let view = img.view();
                let (mut blurred, mut tmp16) = (GrayImage::default(), Vec::new());
                canny::blur5(&view, &mut tmp16, &mut blurred);
                let (mut edges, mut cs) = (GrayImage::default(), canny::CannyScratch::default());
                canny::canny(&view, &canny::CannyParams::default(), &mut cs, &mut edges);
                let (mut smooth, mut tmp32) = (GrayImage::default(), Vec::new());
                filter::mean5_gauss7(&view, &mut tmp32, &mut smooth);
                let params = threshold::AdaptiveThresholdParams { window_px: window, offset: 4.5 };
                let (mut dark, mut bright) = (GrayImage::default(), GrayImage::default());
                let mut band = integral::RowBand::default();
                threshold::adaptive_threshold_mean(&view, &params, &mut band, &mut dark);
                threshold::adaptive_threshold_mean_bright(&view, &params, &mut band, &mut bright);
                [blurred, edges, smooth, dark, bright].map(|i| i.as_slice().to_vec())
            };
            let wide = run();
            let narrow = crate::cpu::portable(run);
            proptest::prop_assert_eq!(wide, narrow);
        }
    }

    proptest::proptest! {
        #[test]
        fn radix_sort_sorts(
            values in proptest::collection::vec(proptest::num::u32::ANY, 0..300),
            shift in 0u32..32,
        ) {
            let mut values: Vec<u32> = values.into_iter().map(|v| v >> shift).collect();
            let mut expected = values.clone();
            expected.sort_unstable();
            super::radix_sort_u32(&mut values, &mut Vec::new());
            proptest::prop_assert_eq!(values, expected);
        }
    }

    #[test]
    fn next_nonzero_finds_the_first_set_byte_across_words() {
        let mut row = [0u8; 27];
        assert_eq!(next_nonzero(&row, 0), 27);
        row[19] = 3;
        row[25] = 1;
        assert_eq!(next_nonzero(&row, 0), 19);
        assert_eq!(next_nonzero(&row, 19), 19);
        assert_eq!(next_nonzero(&row, 20), 25);
        assert_eq!(next_nonzero(&row, 26), 27);
        assert_eq!(next_nonzero(&row, 27), 27);
    }
}
