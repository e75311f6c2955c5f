//! AFL++ on `touchdown::fuzzing::pnm_stream`: its documentation says what the bytes are and
//! what is checked.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        touchdown::fuzzing::pnm_stream(data);
    });
}
