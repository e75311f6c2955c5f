//! AFL++ on `touchdown::fuzzing::eval_files`: its documentation says what the bytes are and
//! what is checked.
fn main() {
    afl::fuzz!(|data: &[u8]| {
        touchdown::fuzzing::eval_files(data);
    });
}
