//! Target 5 (part): the PGM/PPM stream reader (`--source -`, frames piped in): every image
//! read or a clear error, no panic, no allocation beyond what the bytes can fill.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        let mut reader = std::io::Cursor::new(data);
        for _ in 0..64 {
            match touchdown::io::frames::read_pnm(&mut reader) {
                Ok(Some(_)) => continue,
                Ok(None) | Err(_) => break,
            }
        }
    });
}
