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

#[cfg(test)]
mod tests {
    use super::next_nonzero;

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
