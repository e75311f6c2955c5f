//! AFL++ on `touchdown::fuzzing::mavlink_bytes`: its documentation says what the bytes are and
//! what is checked.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        touchdown::fuzzing::mavlink_bytes(data);
    });
}
