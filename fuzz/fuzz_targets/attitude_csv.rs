//! AFL++ on `touchdown::fuzzing::attitude_csv`: its documentation says what the bytes are and
//! what is checked.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        touchdown::fuzzing::attitude_csv(data);
    });
}
