//! AFL++ on `touchdown::fuzzing::chessboard`: its documentation says what the bytes are and
//! what is checked.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        touchdown::fuzzing::chessboard(data);
    });
}
