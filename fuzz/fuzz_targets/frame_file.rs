//! AFL++ on `touchdown::fuzzing::frame_file`: its documentation says what the bytes are and
//! what is checked.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        touchdown::fuzzing::frame_file(data);
    });
}
